"""The planner's view of the other robots of its fleet: the claims it hears (``ClaimBook``), the
poses they share on ``liftnav/<robot>/nav/pose``, and its own claim as a lease (stage, queue
place, renewal). ``FleetView`` answers "may I board now?" with ``core_arbitration``'s rules;
the planner acts on the answer. Never the simulator's truth: only what the bus carries.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_arbitration import (
    ArbitrationParams,
    ClaimBook,
    Lease,
    OtherRobot,
    Turn,
    boarding_turn,
    car_capacity,
    renew_due,
)
from services.task_planner.core_geometry import along_door, in_car, signed_door_distance
from services.task_planner.core_mission import Mission, Observations
from shared.msgs import ElevatorClaim, Header, PoseEstimate

POSE_FRESH_S = 3.0  # a shared pose older than this says nothing about where that robot is now
DOORWAY_DEPTH_M = 0.8  # in front of the door line this deep (and the door's width) is its doorway

STAGES = {
    "go_to_elevator": "approaching",
    "wait_car": "waiting",
    "enter": "boarding",
    "ride": "riding",
    "wait_clear": "exiting",
    "exiting": "exiting",
}


def arbitration_params(cfg: TaskPlannerConfig) -> ArbitrationParams:
    return ArbitrationParams(
        claim_ttl_s=cfg.claim_ttl_s,
        renew_s=cfg.claim_renew_s,
        settle_s=cfg.claim_settle_s,
        footprint_m2=cfg.car_footprint_m2,
        max_robots_per_car=cfg.max_robots_per_car,
    )


def claim_stage(path: list[str]) -> str:
    """The claim's stage for the chart's active states ("" once the robot is out of the car)."""
    for state in reversed(path):
        if state in STAGES:
            return STAGES[state]
    return ""


@dataclass
class FleetView:
    robot: str
    config: TaskPlannerConfig
    obs: Observations
    book: ClaimBook = field(init=False)
    since_ns: int = 0  # when this robot began waiting for its current car
    last_sent_ns: int | None = None
    holding: bool = False  # its last word on its car was a claim, not a release
    last_stage: str = ""

    def __post_init__(self) -> None:
        self.params = arbitration_params(self.config)
        self.book = ClaimBook(self.robot, self.params)

    @property
    def poses(self) -> dict[str, PoseEstimate]:
        return self.obs.robots

    def on_pose(self, robot: str, msg: PoseEstimate) -> None:
        if robot and robot != self.robot:
            self.obs.robots[robot] = msg

    def new_car(self, now_ns: int) -> None:
        """A car was chosen (or switched to): a new place at the end of its queue."""
        self.since_ns, self.last_sent_ns = now_ns, None

    def claim(self, m: Mission, action: str, stage: str, now_ns: int) -> ElevatorClaim:
        assert m.elevator is not None
        if action == "claim":
            self.last_sent_ns, self.last_stage = now_ns, stage
        self.holding = action == "claim"
        return ElevatorClaim(
            header=Header(stamp_ns=now_ns, frame="", robot=self.robot),
            elevator_id=m.elevator.id,
            claimant=self.robot,
            from_floor=m.start_floor,
            to_floor=m.target_floor,
            action=action,  # type: ignore[arg-type]
            expires_ns=now_ns + int(self.params.claim_ttl_s * 1e9),
            stage=stage or "waiting",  # type: ignore[arg-type]
            since_ns=self.since_ns or now_ns,
            footprints=1,
        )

    def renew_due(self, now_ns: int, stage: str) -> bool:
        """Time to renew, or the robot moved on in its ride (the others hear it at once)."""
        return stage != self.last_stage or renew_due(self.last_sent_ns, now_ns, self.params)

    def robots_at(self, m: Mission, floor: str, now_ns: int) -> list[OtherRobot]:
        """Other robots whose fresh shared pose puts them in the car or its doorway at ``floor``."""
        assert m.elevator is not None
        door = m.elevator.stops.get(floor)
        out = []
        for robot, p in self.poses.items():
            if (
                door is None
                or p.floor_id != floor
                or (now_ns - p.header.stamp_ns) / 1e9 > POSE_FRESH_S
            ):
                continue
            x, y = p.pose.x, p.pose.y
            d = signed_door_distance(door, x, y)
            doorway = (
                -DOORWAY_DEPTH_M < d <= 0.0 and abs(along_door(door, x, y)) < door.width_m / 2 + 0.2
            )
            out.append(OtherRobot(robot, in_car(m.elevator, floor, x, y), doorway))
        return [r for r in out if r.in_car or r.in_doorway]

    def riders_xy(self, m: Mission, floor: str, now_ns: int) -> list[tuple[float, float]]:
        """Where the other robots in the car stand (the riding spot keeps clear of them too)."""
        assert m.elevator is not None
        return [
            (p.pose.x, p.pose.y)
            for r, p in self.poses.items()
            if p.floor_id == floor
            and (now_ns - p.header.stamp_ns) / 1e9 <= POSE_FRESH_S
            and floor in m.elevator.stops
            and in_car(m.elevator, floor, p.pose.x, p.pose.y)
        ]

    def queue_slot(self, m: Mission, now_ns: int) -> int:
        """How many other robots wait for this car at this floor ahead of this one."""
        assert m.elevator is not None
        mine = (self.since_ns or now_ns, self.robot)
        return sum(
            1
            for o in self.book.on_car(m.elevator.id, now_ns)
            if o.stage in ("approaching", "waiting")
            and o.from_floor == m.start_floor
            and o.queue_key() < mine
        )

    def turn(self, m: Mission, now_ns: int) -> Turn:
        """May this robot board its car at its start floor now?"""
        assert m.elevator is not None
        e, floor = m.elevator, m.start_floor
        self.book.expire(now_ns)
        car = self.obs.car_view(e.id)
        people = car.people_in_car if car is not None else 0
        capacity = car_capacity(e.car_width_m * e.car_depth_m, people, self.params)
        me = Lease(
            self.robot,
            e.id,
            floor,
            m.target_floor,
            "waiting",
            self.since_ns or now_ns,
            now_ns + int(self.params.claim_ttl_s * 1e9),
        )
        return boarding_turn(
            me,
            self.book.on_car(e.id, now_ns),
            floor,
            capacity,
            now_ns,
            self.params,
            self.robots_at(m, floor, now_ns),
        )
