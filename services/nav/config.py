"""Configuration of the nav service: one frozen dataclass per part, loaded by ``shared.config``
(an unknown or mistyped field raises ``ConfigError`` naming the field and the fix).

The costmaps' ``layers`` lists pick which layers run and in what order, as Nav2's ``plugins``:
each entry is ``{name, type, ...params}`` with type ``static``, ``obstacle``, ``inflation`` or
``people``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from services.nav.core_amcl import AmclParams
from services.nav.core_freshness import FreshnessParams
from services.nav.core_global_planner import GlobalPlannerParams
from services.nav.core_recovery import RecoveryParams
from services.nav.core_teb import TebParams
from shared.config import ConfigError

LAYER_TYPES = ("static", "obstacle", "inflation", "people")
CONTROLLER_PLUGINS = ("teb",)  # the rows of services/nav/plugins.py CONTROLLERS


@dataclass(frozen=True)
class LayerSpec:
    name: str
    type: str
    params: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_config(cls, item: Any, where: str) -> LayerSpec:
        """``{name, type, ...params}`` of a costmap's ``layers`` list."""
        if not isinstance(item, dict) or item.get("type") not in LAYER_TYPES:
            raise ConfigError(
                f"{where}.type: must be one of {', '.join(LAYER_TYPES)}, got {item!r}"
            )
        params = {k: v for k, v in item.items() if k not in ("name", "type")}
        return cls(str(item.get("name", item["type"])), item["type"], params)


def _default_global_layers() -> tuple[LayerSpec, ...]:
    return (
        LayerSpec("static", "static", {"unknown_cost": 254}),
        LayerSpec(
            "obstacle",
            "obstacle",
            {"obstacle_max_range_m": 4.0, "raytrace_max_range_m": 5.0, "wall_tolerance_m": 0.15},
        ),
        LayerSpec(
            "inflation", "inflation", {"inflation_radius_m": 0.9, "cost_scaling_factor": 4.0}
        ),
    )


def _default_local_layers() -> tuple[LayerSpec, ...]:
    return (
        LayerSpec("static", "static", {"unknown_cost": 254}),
        LayerSpec("obstacle", "obstacle"),
        LayerSpec("people", "people"),
        LayerSpec(
            "inflation", "inflation", {"inflation_radius_m": 0.7, "cost_scaling_factor": 5.0}
        ),
    )


@dataclass(frozen=True)
class CostmapParams:
    layers: tuple[LayerSpec, ...] = ()
    width_m: float = 6.0  # rolling window only
    height_m: float = 6.0
    update_period_s: float = 0.2  # global costmap obstacle/people refresh

    def __post_init__(self) -> None:
        names = [s.name for s in self.layers]
        if len(set(names)) != len(names):
            raise ConfigError(f"layers: layer names must be unique, got {names}")


@dataclass(frozen=True)
class ControllerParams:
    plugin: str = "teb"  # the local controller (services/nav/plugins.py CONTROLLERS)
    control_rate_hz: float = 10.0
    replan_period_s: float = 1.0
    replan_switch_ratio: float = (
        0.9  # a periodic replan is taken only if this much shorter than the rest of the route
    )
    local_goal_distance_m: float = 2.2  # the TEB's goal: this far along the global path
    rotate_in_place_rad: float = 1.1  # heading error to the path above which the robot turns first
    rotate_gain: float = 1.5
    turn_in_place_factor: float = 0.8  # turns in place go at least this share of w_max: a turn
    # sweeps only the footprint's circle, so the people and elevator factors (which would make the
    # turn to face the door half of a car entry) slow driving only; stale data slows turns too
    final_approach_m: float = 0.45  # inside it a proportional pose controller replaces the band
    goal_latch_m: float = 0.1  # once within tolerance, turning to the goal's yaw goes on unless the
    # pose estimate moves this much farther (Nav2's stateful goal checker): AMCL's jitter while
    # turning in a car flipped the robot between facing the door and facing the spot, 17 s round
    people_slow_radius_m: float = 1.8
    people_speed_factor: float = 0.5
    elevator_speed_factor: float = 0.5
    precise_speed_factor: float = 0.5
    elevator_zone_margin_m: float = 1.0  # the elevator zone: car polygon grown by this much
    teb_fail_limit: int = 5  # infeasible bands in a row before a forced replan and a fresh band
    brake_decel_mps2: float = 1.0  # the base's braking (the sim's robot: 1.0): the safety stop
    # looks ahead until the robot could have stopped after the next command
    pose_publish_period_s: float = 0.1
    status_publish_period_s: float = 0.5


@dataclass(frozen=True)
class NavConfig:
    robot_radius_m: float = (
        0.42  # disc for the recoveries' clearance probes (the footprint's circumscribed radius)
    )
    robot_length_m: float = 0.6  # rectangular footprint for collision checks
    robot_width_m: float = 0.6
    footprint_margin_m: float = (
        0.05  # the local plan's first poses keep this from obstacle cell centres
    )
    safety_margin_m: float = 0.03  # the safety stop: the footprint 0.3 s ahead keeps this
    reverse_margin_m: float = 0.08  # ... this when backing: the lidar does not see behind, so
    # there only the map places the walls, a few cm off with the pose estimate's error
    person_clearance_m: float = (
        0.0  # ... and this from every tracked person's centre, riders included (0: off:
    )
    # a phantom track, on a door jamb say, would hold the robot on the door line)
    rider_clearance_m: float = 0.3  # ... and this from every track standing in an elevator car
    # off its door strip (riders: the lidar sees only their legs, and riders in the car being
    # entered have no proxemic cost; 0: off)
    amcl: AmclParams = AmclParams()
    global_costmap: CostmapParams = CostmapParams(layers=_default_global_layers())
    local_costmap: CostmapParams = CostmapParams(layers=_default_local_layers())
    planner: GlobalPlannerParams = GlobalPlannerParams()
    teb: TebParams = TebParams()
    recovery: RecoveryParams = RecoveryParams()
    controller: ControllerParams = ControllerParams()
    freshness: FreshnessParams = (
        FreshnessParams()
    )  # speed limit by the age of scans, odometry, people
    initial_floor: str = ""
    initial_location: str = ""  # a location name of the building file (its floor: initial_floor)
    initial_sigma_xy_m: float = 0.2
    initial_sigma_yaw_rad: float = 0.1
    floor_switch_updates: int = (
        8  # AMCL updates without motion after a floor switch (the robot stands at the car)
    )
    # after a restart nav starts from its saved pose, which is up to 1 s old, and the base coasts
    # until its command watchdog (0.5 s) stops it: up to 0.9 m and 80 degrees the robot may have
    # moved since. The pose carried forward by the odometry since it was saved is spread by
    # restart_odom_sigma_* (odometry's slip over that stretch); one without odometry (an older
    # file, a base restarted too) by restart_sigma_*; either settles on this many updates
    # standing still
    restart_sigma_xy_m: float = 0.4
    restart_sigma_yaw_rad: float = 0.7
    restart_odom_sigma_xy_m: float = 0.05
    restart_odom_sigma_yaw_rad: float = 0.05
    restart_settle_updates: int = 30
    seed: int = 0

    def __post_init__(self) -> None:
        validate(self)


def validate(cfg: NavConfig) -> None:
    """The checks across fields and sections (``NavConfig.__post_init__``)."""
    problems = []
    if cfg.floor_switch_updates < 0:
        problems.append("floor_switch_updates: must be >= 0")
    if not cfg.robot_radius_m > 0:
        problems.append("robot_radius_m: must be > 0")
    if cfg.controller.control_rate_hz < 10:
        problems.append("controller.control_rate_hz: must be >= 10 (cmd_vel at 10 Hz or more)")
    if not cfg.local_costmap.width_m > 1 or not cfg.local_costmap.height_m > 1:
        problems.append("local_costmap.width_m/height_m: must exceed 1 m")
    if cfg.controller.plugin not in CONTROLLER_PLUGINS:
        problems.append(
            f"controller.plugin: use one of {', '.join(CONTROLLER_PLUGINS)}, not "
            f"{cfg.controller.plugin!r}"
        )
    if cfg.planner.algorithm not in ("dijkstra", "astar"):
        problems.append(f"planner.algorithm: use dijkstra or astar, not {cfg.planner.algorithm!r}")
    if cfg.recovery.relocalize_updates < 1:
        problems.append("recovery.relocalize_updates: must be at least 1")
    for name in cfg.recovery.behaviors:
        if name not in ("relocalize", "clear_costmaps", "rotate", "back_up"):
            problems.append(
                f"recovery.behaviors: unknown behavior {name!r} (use relocalize, clear_costmaps, "
                "rotate, back_up)"
            )
    if cfg.teb.min_poses < 3 or cfg.teb.max_poses < cfg.teb.min_poses:
        problems.append("teb.min_poses/max_poses: need 3 <= min_poses <= max_poses")
    for cm_name in ("global_costmap", "local_costmap"):
        if not any(s.type == "static" for s in getattr(cfg, cm_name).layers):
            problems.append(f"{cm_name}.layers: needs a static layer")
    if problems:
        raise ConfigError("; ".join(problems))
