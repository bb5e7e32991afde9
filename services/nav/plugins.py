"""The navigator's two plugins, chosen in config as Nav2's planner and controller servers load
theirs: the global planner (``planner.algorithm``: dijkstra as the paper's navfn, or astar) and
the local controller (``controller.plugin``: teb, the timed elastic band). Another controller is
one class with the ``LocalController`` methods and one row of ``CONTROLLERS``; the navigator
does not change.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from services.nav.config import NavConfig
from services.nav.controller import DriveCommand, TebController
from services.nav.core_costmap import Costmap2D
from services.nav.core_global_planner import GlobalPlannerParams, Plan, PlanningGraph, plan
from shared.distance_field import DistanceField


class GlobalPlanner(Protocol):
    def plan(
        self,
        cm: Costmap2D,
        start_xy: tuple[float, float],
        goal_xyyaw: tuple[float, float, float],
        graph: PlanningGraph | None = None,
        within_cost: float | None = None,
    ) -> Plan: ...


class LocalController(Protocol):
    infeasible: int  # infeasible commands in a row (the navigator replans after teb_fail_limit)
    in_car: bool  # the robot stands in a car: no moving out of a contact, no creeping back
    scan_points: np.ndarray  # (M, 2) lidar points round the robot, kept clear by the safety stop

    def reset(self, new_goal: bool = False) -> None: ...

    def command(
        self,
        pose,
        vel,
        path: np.ndarray,
        idx: int,
        goal,
        tolerance_m: float,
        yaw_tolerance_rad: float,
        field: DistanceField,
        people: np.ndarray,
        speed_factor: float,
        period_s: float,
        bodies: np.ndarray | None = None,
        turn_factor: float | None = None,
        riders: np.ndarray | None = None,
    ) -> DriveCommand: ...

    def note_cycle(self, now_ns: int) -> None: ...

    def safe(
        self,
        pose,
        v: float,
        w: float,
        field: DistanceField,
        horizon_s: float | None = None,
        bodies: np.ndarray | None = None,
        riders: np.ndarray | None = None,
        v_now: float | None = None,
    ) -> bool: ...

    def escape(self, pose, field: DistanceField) -> tuple[float, float]: ...


class GridPlanner:
    """Dijkstra or A* on the costmap's planning grid (``core_global_planner``)."""

    def __init__(self, params: GlobalPlannerParams) -> None:
        self.params = params

    def plan(
        self,
        cm: Costmap2D,
        start_xy: tuple[float, float],
        goal_xyyaw: tuple[float, float, float],
        graph: PlanningGraph | None = None,
        within_cost: float | None = None,
    ) -> Plan:
        return plan(cm, start_xy, goal_xyyaw, self.params, graph, within_cost)


CONTROLLERS: dict[str, Callable[[NavConfig], LocalController]] = {"teb": TebController}


def make_planner(cfg: NavConfig) -> GlobalPlanner:
    return GridPlanner(cfg.planner)


def make_controller(cfg: NavConfig) -> LocalController:
    return CONTROLLERS[cfg.controller.plugin](cfg)
