"""task_planner configuration: a frozen dataclass loaded from YAML and validated."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

from shared.config import ConfigError


@dataclass(frozen=True)
class TaskPlannerConfig:
    robot_width_m: float = 0.6
    robot_length_m: float = 0.6
    boarding_policy: Literal["empty_only", "room_for_robot"] = "room_for_robot"
    room_margin: float = 1.5  # free car area needed: margin x robot footprint
    front_distance_m: float = 1.1  # where to wait, in front of the door line, if no named location
    wait_side_m: float = (
        0.8  # wait this far beside the door's axis (people come out straight); 0: on the axis
    )
    car_target_depth: float = (
        0.65  # share of the car depth where the robot rides: deep enough (1.04 m in a
    )
    # 1.6 m car) that a person standing beside it can pass in front of it to the door
    spot_clearance_m: float = (
        0.75  # room_for_robot: the chosen riding spot this far from everyone in the car
    )
    enter_timeout_s: float = 25.0  # no progress into the car for this long: back out
    enter_tolerance_m: float = 0.12  # position tolerance of the enter_elevator goal
    min_car_depth_m: float = (
        0.5  # the robot's centre this far past the door line before riding (off the light curtain)
    )
    max_entry_attempts: int = (
        4  # boarding tries (entered, then backed out or refused) before giving up
    )
    call_timeout_s: float = 60.0  # no door opening this long after a call: call again
    call_all_cars: bool = (
        False  # also call every other car in the lobby serving both floors; switch to one
    )
    lobby_radius_m: float = (
        8.0  # ... whose door is this close to the chosen car's (when ours is late or full)
    )
    max_recalls: int = 6
    let_out_s: float = 1.0  # after the door opens, give people this long to come out first
    lantern_max_age_s: float = (
        3.0  # a hall-lantern reading older than this is not trusted (not in view)
    )
    let_out_max_s: float = 15.0
    ride_timeout_s: float = 90.0  # no arrival this long: ask again to press the floor
    make_room_after_s: float = (
        4.0  # a stop's door open this long with riders behind the robot: move aside
    )
    ask_again_held_s: float = (
        20.0  # a stop's door (not our floor) open this long: ask for the floor again
    )
    stuck_in_car_s: float = (
        45.0  # a stop's door (not our floor, not where we boarded) open this long: step out
    )
    # (longer than a controller takes to nudge a held door shut, typ. 20-30 s and a slow close:
    # stepping out before, the nudged door shuts on the robot in the doorway)
    exit_wait_max_s: float = 20.0  # waiting for a clear doorway before trying anyway
    relocalize_timeout_s: float = 8.0
    nav_retries: int = (
        4  # an ordinary leg is sent again this often, 2 s x its failures later each time
    )
    nav_lost_s: float = 3.0  # nav reports no/other goal this long: resend ours (nav restarted)
    status_period_s: float = 0.5
    goal_tolerance_m: float = 0.25
    claim_ttl_s: float = 20.0  # a car's claim not renewed this long is dead (its robot crashed)
    claim_renew_s: float = 2.0  # the claim is renewed this often while the robot needs the car
    claim_settle_s: float = (
        3.0  # a new claim waits this long before boarding (others' claims heard)
    )
    car_footprint_m2: float = (
        1.2  # one robot's room in a car (its size and clearance): capacity unit
    )
    max_robots_per_car: int = 2
    robots: tuple[str, ...] = ()  # the deployment's robots (--robots); () = any robot
    goal_lease_s: float = (
        3.0  # nav stops a goal of ours it hears nothing about for this long (a planner restart)
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name.endswith(("_m", "_s")) and not (
                isinstance(v, (int, float)) and (v > 0 or f.name == "wait_side_m" and v == 0)
            ):
                raise ConfigError(
                    f"task_planner config: {f.name} must be a positive number, got {v!r}"
                )
        if self.boarding_policy not in ("empty_only", "room_for_robot"):
            raise ConfigError(
                f"task_planner config: boarding_policy must be empty_only or room_for_robot, "
                f"got {self.boarding_policy!r}"
            )
        if self.claim_renew_s * 2 > self.claim_ttl_s:
            raise ConfigError(
                f"task_planner config: claim_renew_s ({self.claim_renew_s}) "
                f"must be at most half of "
                f"claim_ttl_s ({self.claim_ttl_s}), or one lost renewal ends a live claim"
            )
        if self.max_robots_per_car < 1:
            raise ConfigError(
                f"task_planner config: max_robots_per_car must be at least 1, "
                f"got {self.max_robots_per_car}"
            )
        if self.max_entry_attempts < 1:
            raise ConfigError(
                f"task_planner config: max_entry_attempts must be at least 1, "
                f"got {self.max_entry_attempts}"
            )
        if not 0.1 <= self.car_target_depth <= 0.9:
            raise ConfigError(
                f"task_planner config: car_target_depth must be in [0.1, 0.9], "
                f"got {self.car_target_depth}"
            )
