"""What the planner core works with: the actions it asks the node to execute, what it has
observed, and the state of one mission."""

from __future__ import annotations

from dataclasses import dataclass, field

from shared.building import Elevator
from shared.doors import fresh_doors
from shared.msgs import (
    DoorState,
    ElevatorClaim,
    FloorState,
    HallLantern,
    HelpRequest,
    NavGoal,
    NavStatus,
    PeopleTracks,
    PoseEstimate,
    TaskGoal,
)


# -- actions the node executes --------------------------------------------------------------------
@dataclass(frozen=True)
class SendNavGoal:
    goal: NavGoal


@dataclass(frozen=True)
class CancelNav:
    reason: str


@dataclass(frozen=True)
class AskHelp:
    request: HelpRequest


@dataclass(frozen=True)
class PublishClaim:
    claim: ElevatorClaim


Action = SendNavGoal | CancelNav | AskHelp | PublishClaim


@dataclass
class Observations:
    pose: PoseEstimate | None = None
    nav: NavStatus | None = None
    doors: dict[str, DoorState] = field(
        default_factory=dict
    )  # latest per elevator (the monitor reports each in range)
    floor: FloorState | None = None
    people: PeopleTracks | None = None
    other_claims: dict[str, ElevatorClaim] = field(default_factory=dict)  # claimant -> claim
    robots: dict[str, PoseEstimate] = field(default_factory=dict)  # other robots' shared poses
    lanterns: dict[str, HallLantern] = field(default_factory=dict)  # latest per elevator

    def lantern(self, elevator_id: str, now_ns: int, max_age_s: float) -> str:
        """The direction the car's hall lantern shows ("up", "down", "none"), or "unknown" when
        none was read in the last ``max_age_s``."""
        lt = self.lanterns.get(elevator_id)
        if lt is None or (lt.header.stamp_ns and now_ns - lt.header.stamp_ns > max_age_s * 1e9):
            return "unknown"
        return lt.direction

    def on_door(self, msg: DoorState) -> None:
        if msg.elevator_id:
            self.doors[msg.elevator_id] = msg

    def door_state(self, elevator_id: str) -> str:
        """The monitor's debounced state of this elevator's door ("unknown" if it is not in view:
        not reported with the latest scan)."""
        d = fresh_doors(self.doors).get(elevator_id) if elevator_id else None
        return d.state if d is not None else "unknown"

    def car_view(self, elevator_id: str):
        """people_tracker's occupancy of this elevator's car, if it sees into it."""
        p = self.people
        if (
            p is None
            or p.car is None
            or not elevator_id
            or not p.car.observed
            or p.car.elevator_id != elevator_id
        ):
            return None
        return p.car

    def someone_exiting(self, elevator_id: str) -> bool:
        car = self.car_view(elevator_id)
        return bool(car is not None and (car.someone_exiting or car.doorway_blocked))

    def doorway_blocked(self, elevator_id: str) -> bool:
        car = self.car_view(elevator_id)
        return bool(car is not None and car.doorway_blocked)


@dataclass
class Mission:
    goal: TaskGoal
    target_floor: str
    target_pose: tuple[float, float, float]
    start_floor: str
    accepted_ns: int
    elevator: Elevator | None = None
    recalls: int = 0
    rides: int = 0
    arrived_at: str = ""  # the floor of the last counted arrival, until the car moves again
    wrong_floor_stops: int = 0
    nav_failures: int = 0  # all nav failures and rejections of the mission
    leg_failures: int = (
        0  # failures of the current ordinary leg (to the elevator front, to the destination)
    )
    car_spot: tuple[float, float, float] | None = (
        None  # where in the car to ride (chosen at boarding; None: the car pose)
    )
    bad_spots: list = field(default_factory=list)  # spots nav found no way to, this boarding
    car_blocked: bool = False  # no way into the car at this stop: let it go and take the next
    entries: int = 0  # enter_elevator goals sent (each boarding try, each nudge deeper)
    boardings: int = 0  # boarding tries
    exit_tries: int = 0  # ways out tried at this stop (nav found no path past people in front)
    wrong_way_cars: int = 0  # cars let go because their lantern showed the other direction
    phase_ns: dict[str, int] = field(default_factory=dict)  # time spent per phase
    stop_open_since_ns: int | None = (
        None  # riding: when the door opened at this stop (None: moving, closed)
    )
    made_room: bool = False  # riding: the robot moved aside at this stop already
    asked_at_stop: bool = False  # riding: asked for its floor again at this stop already
    room_spot: tuple[float, float, float] | None = None  # where making room goes
    boarded_at: str = ""  # the floor the robot boarded this car at
    ended_ns: int = 0
