"""Where the robot stands relative to its car, and where it waits, rides and gets out: the
task planner's geometry and perception lookups. ``CarView`` reads the building, the config and
the planner's latest observations; each lookup takes the mission it is about (its car, floors,
chosen riding spot) and decides nothing: the planner acts on what it says."""

from __future__ import annotations

import math

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_geometry import (
    along_door,
    car_pose,
    car_spots,
    choose_spot,
    exit_poses,
    in_car,
    lobby_cars,
    room_spot,
    signed_door_distance,
    waiting_pose,
)
from services.task_planner.core_mission import Mission, Observations
from shared.building import Building

FACE_DOOR_TOLERANCE_RAD = (
    0.5  # riding facing farther from the door than this: turn (the lidar must see it)
)


class CarView:
    def __init__(self, building: Building, config: TaskPlannerConfig, obs: Observations) -> None:
        self.building, self.config, self.obs = building, config, obs

    def lobby_cars(self, m: Mission) -> list:
        assert m.elevator is not None
        if not self.config.call_all_cars:
            return [m.elevator]
        return lobby_cars(
            self.building, m.elevator, m.start_floor, m.target_floor, self.config.lobby_radius_m
        )

    def other_open_car(self, m: Mission, now_ns: int):
        """Another car of the lobby (all were called) whose door the monitor sees open, if any."""
        assert m.elevator is not None
        claimed = {
            c.elevator_id for c in self.obs.other_claims.values() if c.expires_ns > now_ns
        }  # another robot's
        return next(
            (
                e
                for e in self.lobby_cars(m)
                if e.id not in (m.elevator.id, *claimed) and self.obs.door_state(e.id) == "open"
            ),
            None,
        )

    def door(self, m: Mission | None) -> str:
        """The monitor's state of the mission's car door ("open", "closed", "unknown")."""
        return self.obs.door_state(elevator_id(m))

    def door_closing(self, m: Mission | None) -> bool:
        """The monitor's debounced ``closed`` only: its gamma collapses for a scan whenever the
        door leaves the lidar's view (the robot turning in the doorway), which is no closing."""
        return self.door(m) == "closed"

    def has_room(self, m: Mission) -> bool:
        """Boarding policy: ``empty_only`` as the paper's experiment, or ``room_for_robot``;
        sets the mission's riding spot."""
        car = self.obs.car_view(elevator_id(m))
        if car is None:
            return False  # cannot see into the car: do not board blind
        if car.doorway_blocked:
            return False
        m.bad_spots = []
        if self.config.boarding_policy == "empty_only":
            m.car_spot = None  # the car pose
            return car.people_in_car == 0
        need = self.config.room_margin * self.config.robot_width_m * self.config.robot_length_m
        m.car_spot = self.free_spot(m)
        return car.free_area_m2 >= need and m.car_spot is not None

    def free_spot(self, m: Mission) -> tuple[float, float, float] | None:
        """Where to ride: the car pose, else the nearest turning spot clear of everyone in it."""
        cfg = self.config
        spots = car_spots(
            m.elevator,
            m.start_floor,
            cfg.car_target_depth,
            cfg.robot_width_m,
            cfg.robot_length_m,
            min_depth_m=cfg.min_car_depth_m,
        )
        tracks = self.obs.people.tracks if self.obs.people is not None else []
        riders = [(t.x, t.y) for t in tracks if in_car(m.elevator, m.start_floor, t.x, t.y)]
        riders += [
            (p.pose.x, p.pose.y)
            for p in self.obs.robots.values()  # other robots riding (shared poses)
            if p.floor_id == m.start_floor and in_car(m.elevator, m.start_floor, p.pose.x, p.pose.y)
        ]
        door = m.elevator.stops[m.start_floor]
        for x, y in riders:  # someone just inside the door blocks the way in, whatever spot is free
            if (
                signed_door_distance(door, x, y) < cfg.min_car_depth_m + 0.2
                and abs(along_door(door, x, y)) < door.width_m / 2 + cfg.robot_width_m / 2
            ):
                return None
        return choose_spot(spots, riders, cfg.spot_clearance_m, exclude=m.bad_spots)

    def waiting_pose(self, m: Mission, slot: int = 0) -> tuple[float, float, float]:
        """Where to wait; ``slot`` > 0 when other robots wait for the same car (their queue places
        ahead of this one): slot 1 the other side of the door, 2 and 3 a robot's length farther
        back."""
        assert m.elevator is not None
        toward = len(self.lobby_cars(m)) > 1  # between the called cars: the lidar sees their doors
        x, y, yaw = waiting_pose(
            self.building,
            m.elevator,
            m.start_floor,
            self.config.front_distance_m,
            self.config.wait_side_m,
            toward_others=toward != bool(slot % 2),
        )
        back = (slot // 2) * (self.config.robot_length_m + 0.4)
        nx, ny = m.elevator.stops[m.start_floor].inward_normal
        return (x - nx * back, y - ny * back, yaw)

    def car_pose(self, m: Mission) -> tuple[float, float, float]:
        return car_pose(m.elevator, m.start_floor, self.config.car_target_depth)

    def turn_to_face_door(self, m: Mission) -> tuple[str, tuple[float, float, float]] | None:
        """Riding facing away from the door (it shut while the robot turned, or a back-out ended
        in the car): the (floor, pose) to turn to in place, or the lidar (which does not look
        behind) never sees the door open at the target floor. None when it faces the door."""
        p = self.obs.pose
        if p is None or p.floor_id not in m.elevator.stops:
            return None
        door = m.elevator.stops[p.floor_id]
        nx, ny = door.inward_normal
        yaw = math.atan2(
            -ny, -nx
        )  # facing the door as nav's enter goal does: out along the car's axis
        if abs(math.remainder(yaw - p.pose.yaw, 2 * math.pi)) <= FACE_DOOR_TOLERANCE_RAD:
            return None
        return p.floor_id, (p.pose.x, p.pose.y, yaw)

    def exit_poses(self, m: Mission, floor: str = "") -> list[tuple[float, float, float]]:
        """Ways out of the car at ``floor`` (default: the target floor)."""
        assert m.elevator is not None
        return exit_poses(
            self.building,
            m.elevator,
            floor or m.target_floor,
            self.config.front_distance_m,
            self.config.wait_side_m,
        )

    def spot_making_room(self, m: Mission, floor: str) -> tuple[float, float, float] | None:
        """A riding spot out of the way of the riders behind the robot (deeper in the car than
        it), if one does better than where it stands; None when nobody is behind it."""
        p, door = self.obs.pose, m.elevator.stops.get(floor) if m.elevator else None
        if p is None or door is None or p.floor_id != floor:
            return None
        cfg = self.config
        riders = [
            (t.x, t.y)
            for t in (self.obs.people.tracks if self.obs.people is not None else [])
            if in_car(m.elevator, floor, t.x, t.y)
        ]
        depth = signed_door_distance(door, p.pose.x, p.pose.y)
        behind = [r for r in riders if signed_door_distance(door, *r) > depth + 0.1]
        spots = car_spots(
            m.elevator,
            floor,
            cfg.car_target_depth,
            cfg.robot_width_m,
            cfg.robot_length_m,
            min_depth_m=cfg.min_car_depth_m,
        )
        return room_spot(spots, (p.pose.x, p.pose.y), door, behind, riders, cfg.spot_clearance_m)

    def door_depth(self, m: Mission | None) -> float | None:
        """How far the robot's centre is beyond its elevator's door line [m] (None: unknown)."""
        p = self.obs.pose
        if m is None or m.elevator is None or p is None or p.floor_id not in m.elevator.stops:
            return None
        return signed_door_distance(m.elevator.stops[p.floor_id], p.pose.x, p.pose.y)

    def past_door_line(self, m: Mission | None, margin_m: float = 0.0) -> bool:
        d = self.door_depth(m)
        return d is not None and d > margin_m

    def inside_car(self, m: Mission | None) -> bool:
        return self.past_door_line(m, self.config.robot_length_m / 2)


def elevator_id(m: Mission | None) -> str:
    return m.elevator.id if m is not None and m.elevator is not None else ""
