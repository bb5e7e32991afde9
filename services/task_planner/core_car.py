"""Where the robot stands relative to its car, and where it waits, rides and gets out: the
task planner's geometry and perception lookups (``TaskPlanner`` mixes this in; ``self`` has
its ``mission``, ``obs``, ``config`` and ``building``, and ``_navigate`` for ``_face_door``)."""

from __future__ import annotations

import math

from services.task_planner.core_geometry import (
    along_door,
    car_pose,
    car_spots,
    choose_spot,
    exit_poses,
    in_car,
    lobby_cars,
    on_door_line,
    signed_door_distance,
    waiting_pose,
)

FACE_DOOR_TOLERANCE_RAD = 0.5  # riding facing farther from the door than this: turn (the lidar must see it)


class CarMixin:
    def _lobby_cars(self) -> list:
        m = self.mission
        assert m is not None and m.elevator is not None
        if not self.config.call_all_cars:
            return [m.elevator]
        return lobby_cars(self.building, m.elevator, m.start_floor, m.target_floor, self.config.lobby_radius_m)

    def _other_open_car(self):
        """Another car of the lobby (all were called) whose door the monitor sees open, if any."""
        m = self.mission
        assert m is not None and m.elevator is not None
        claimed = {c.elevator_id for c in self.obs.other_claims.values() if c.expires_ns > self._now_ns}  # another robot's
        return next((e for e in self._lobby_cars() if e.id not in (m.elevator.id, *claimed) and self.obs.door_state(e.id) == "open"), None)

    def _eid(self) -> str:
        m = self.mission
        return m.elevator.id if m is not None and m.elevator is not None else ""

    def _our_door(self) -> str:
        return self.obs.door_state(self._eid())

    def _door_closing(self) -> bool:
        """The monitor's debounced ``closed`` only: its gamma collapses for a scan whenever the
        door leaves the lidar's view (the robot turning in the doorway), which is no closing."""
        return self._our_door() == "closed"

    def _car_has_room(self) -> bool:
        """Boarding policy: ``empty_only`` as the paper's experiment, or ``room_for_robot``."""
        car = self.obs.car_view(self._eid())
        if car is None:
            return False  # cannot see into the car: do not board blind
        if car.doorway_blocked:
            return False
        m = self.mission
        m.bad_spots = []
        if self.config.boarding_policy == "empty_only":
            m.car_spot = None  # the car pose
            return car.people_in_car == 0
        need = self.config.room_margin * self.config.robot_width_m * self.config.robot_length_m
        m.car_spot = self._free_spot()
        return car.free_area_m2 >= need and m.car_spot is not None

    def _free_spot(self) -> tuple[float, float, float] | None:
        """Where to ride: the car pose, else the nearest turning spot clear of everyone in the car."""
        m, cfg = self.mission, self.config
        spots = car_spots(m.elevator, m.start_floor, cfg.car_target_depth, cfg.robot_width_m, cfg.robot_length_m, min_depth_m=cfg.min_car_depth_m)
        tracks = self.obs.people.tracks if self.obs.people is not None else []
        riders = [(t.x, t.y) for t in tracks if in_car(m.elevator, m.start_floor, t.x, t.y)]
        door = m.elevator.stops[m.start_floor]
        for x, y in riders:  # someone just inside the door blocks the way in, whatever spot is free
            if signed_door_distance(door, x, y) < cfg.min_car_depth_m + 0.2 and abs(along_door(door, x, y)) < door.width_m / 2 + cfg.robot_width_m / 2:
                return None
        return choose_spot(spots, riders, cfg.spot_clearance_m, exclude=m.bad_spots)

    def _waiting_pose(self) -> tuple[float, float, float]:
        m = self.mission
        assert m is not None and m.elevator is not None
        return waiting_pose(self.building, m.elevator, m.start_floor, self.config.front_distance_m, self.config.wait_side_m,
                            toward_others=len(self._lobby_cars()) > 1)  # between the called cars: the lidar sees their doors

    def _car_pose(self) -> tuple[float, float, float]:
        m = self.mission
        return car_pose(m.elevator, m.start_floor, self.config.car_target_depth)

    def _face_door(self) -> None:
        """Riding facing away from the door (it shut while the robot turned, or a back-out ended
        in the car): turn in place to face it, or the lidar (which does not look behind) never
        sees it open at the target floor."""
        m, p = self.mission, self.obs.pose
        if p is None or p.floor_id not in m.elevator.stops or self._nav_goal is not None:
            return
        door = m.elevator.stops[p.floor_id]
        nx, ny = door.inward_normal
        yaw = math.atan2(-ny, -nx)  # facing the door as nav's enter goal does: out along the car's axis
        if abs(math.remainder(yaw - p.pose.yaw, 2 * math.pi)) > FACE_DOOR_TOLERANCE_RAD:
            self.last_error = "riding facing away from the door: turning to face it"
            self._navigate(p.floor_id, (p.pose.x, p.pose.y, yaw), "normal")

    def _exit_poses(self) -> list[tuple[float, float, float]]:
        m = self.mission
        assert m is not None and m.elevator is not None
        return exit_poses(self.building, m.elevator, m.target_floor, self.config.front_distance_m, self.config.wait_side_m)

    def _door_depth(self) -> float | None:
        """How far the robot's centre is beyond its elevator's door line [m] (None: unknown)."""
        m, p = self.mission, self.obs.pose
        if m is None or m.elevator is None or p is None or p.floor_id not in m.elevator.stops:
            return None
        return signed_door_distance(m.elevator.stops[p.floor_id], p.pose.x, p.pose.y)

    def _robot_past_door_line(self, margin_m: float = 0.0) -> bool:
        d = self._door_depth()
        return d is not None and d > margin_m

    def _robot_inside_car(self) -> bool:
        return self._robot_past_door_line(self.config.robot_length_m / 2)

    def robot_on_door_line(self) -> bool:
        m, p = self.mission, self.obs.pose
        if m is None or m.elevator is None or p is None or p.floor_id not in m.elevator.stops:
            return False
        return on_door_line(m.elevator.stops[p.floor_id], p.pose.x, p.pose.y, self.config.robot_length_m / 2)
