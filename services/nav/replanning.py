"""When the navigator replans its route: a periodic replan (``replan_period_s``) taken only
when clearly shorter, searched first near the robot (``core_global_planner``'s cost bound),
and at once when the route ahead is blocked, with recovery after three failures."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from services.nav.controller import along_path
from services.nav.core_global_planner import Plan, PlanningError, path_blocked

if TYPE_CHECKING:
    from services.nav.navigator import Navigator


def maybe_replan(ctrl: Navigator, now_ns: int, pose) -> bool:
    g = ctrl.goal
    # The last stretch is driven straight at the goal, without the route (and a robot turning
    # among riders in a car has no free cell to plan from: that is no failure).
    if math.hypot(g.x - pose[0], g.y - pose[1]) <= ctrl.cfg.controller.final_approach_m:
        return False
    due = (now_ns - ctrl._last_plan_ns) / 1e9 >= ctrl.cfg.controller.replan_period_s
    blocked = path_blocked(ctrl.maps.global_cm.master, ctrl.plan.poses, ctrl.path_index)
    if not (due or blocked):
        return False
    left = route_left_m(ctrl)
    try:
        new = None
        if not blocked:  # a periodic replan searches near the robot first (core_global_planner)
            bound = 1.25 * ctrl.plan.cost * left / max(ctrl.plan.length_m, 1e-6) + 2.0
            try:
                new = ctrl._plan_to(ctrl.goal, now_ns, within_cost=bound)
            except PlanningError:
                new = None
        new = new or ctrl._plan_to(ctrl.goal, now_ns)
        ctrl._plan_failures = 0
        if not blocked and not _better(ctrl, new, left):
            return False  # hysteresis: keep the route unless the new one is clearly shorter
        ctrl.plan = new
        ctrl.path_index = 0
        return True
    except PlanningError as exc:
        ctrl._last_plan_ns = now_ns
        if not blocked:
            # the periodic replan found no route (a person beside the robot or at the goal,
            # whose legs the global costmap marks), but the route held is still clear
            return False
        ctrl._plan_failures += 1
        if ctrl._plan_failures >= 3:
            ctrl._begin_recovery(now_ns, pose, f"no path: {exc}")
        return False


def _better(ctrl: Navigator, new: Plan, left_m: float) -> bool:
    """A periodic replan replaces the route only when it is shorter than what is left of the
    current one (``left_m``) by ``replan_switch_ratio`` (two near-equal routes around a block would
    otherwise alternate every second and the robot would turn back and forth)."""
    return new.length_m < ctrl.cfg.controller.replan_switch_ratio * left_m


def route_left_m(ctrl: Navigator) -> float:
    """Metres from the robot along what is left of its route."""
    s = along_path(ctrl.plan.poses)
    i = min(ctrl.path_index, len(s) - 1)
    return float(s[-1] - s[i]) + math.dist(ctrl.pose()[:2], ctrl.plan.poses[i, :2])
