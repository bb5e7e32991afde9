"""Goal checks and modes: why a goal is rejected, how elevator modes set the final pose, and how
fast the robot may go (slower near people, inside the elevator zone and in precise mode).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import msgspec
import numpy as np

from services.nav.core_costmap import LETHAL
from services.nav.core_costmap_layers import StaticLayer
from services.nav.costmaps import grow, point_in_convex

if TYPE_CHECKING:
    from services.nav.navigator import Navigator
    from shared.msgs import NavGoal

ELEVATOR_MODES = ("enter_elevator", "exit_elevator")


def _static_cost(ctrl: Navigator, x: float, y: float) -> int | None:
    """Cost of the static layer (map + door zones) at a point; None off the map."""
    st = next(
        (layer for layer in ctrl.maps.global_cm.layers if isinstance(layer, StaticLayer)), None
    )
    if st is None or st.costs is None:
        return None
    c = int(math.floor((x - st.origin_xy[0]) / st.resolution_m))
    r = int(math.floor((y - st.origin_xy[1]) / st.resolution_m))
    if not (0 <= r < st.costs.shape[0] and 0 <= c < st.costs.shape[1]):
        return None
    return int(st.costs[r, c])


def _raw_value(ctrl: Navigator, x: float, y: float) -> int:
    """The map's own value (-1 unknown, 0..100) at a point."""
    st = next(layer for layer in ctrl.maps.global_cm.layers if isinstance(layer, StaticLayer))
    c = int(math.floor((x - st.origin_xy[0]) / st.resolution_m))
    r = int(math.floor((y - st.origin_xy[1]) / st.resolution_m))
    return int(st.grid[r, c])


def elevator_for(ctrl: Navigator, g: NavGoal) -> str | None:
    """The elevator a mode refers to: the named one, else the car holding the goal (enter) or the
    robot (exit)."""
    if g.elevator_id:
        return (
            g.elevator_id if any(z.elevator_id == g.elevator_id for z in ctrl.maps.zones) else None
        )
    where = (g.x, g.y) if g.mode == "enter_elevator" else ctrl.pose()[:2]
    z = ctrl.maps.zone_of(where, margin_m=0.3)
    return z.elevator_id if z else None


def check_goal(ctrl: Navigator, g: NavGoal) -> str:
    """Empty when the goal can be tried, else the reason it is rejected."""
    if ctrl.maps is None:
        return "no map yet: waiting for the robot's map from map_mux"
    if not ctrl.localized:
        return "not localized yet: send an initial pose (nav/initial_pose)"
    if g.floor_id and g.floor_id != ctrl.floor_id:
        return f"goal is on floor {g.floor_id!r} but the robot is on floor {ctrl.floor_id!r}"
    if (
        not all(math.isfinite(v) for v in (g.x, g.y, g.yaw, g.tolerance_m, g.yaw_tolerance_rad))
        or g.tolerance_m <= 0
        or g.yaw_tolerance_rad <= 0
    ):
        return "bad goal: x, y, yaw must be finite and tolerances positive"
    cost = _static_cost(ctrl, g.x, g.y)
    if cost is None:
        return f"goal ({g.x:.2f}, {g.y:.2f}) is off the map of floor {ctrl.floor_id!r}"
    if g.mode in ELEVATOR_MODES:
        eid = elevator_for(ctrl, g)
        if eid is None:
            where = "the goal" if g.mode == "enter_elevator" else "the robot"
            return f"{g.mode}: {where} is not in an elevator car on floor {ctrl.floor_id!r}" + (
                f" (elevator {g.elevator_id!r} does not stop here)" if g.elevator_id else ""
            )
        if not ctrl.maps.door_open(eid):
            return f"{g.mode}: the door of elevator {eid!r} is not open"
        if g.mode == "enter_elevator":
            z = next(z for z in ctrl.maps.zones if z.elevator_id == eid)
            if not point_in_convex(z.car_polygon, (g.x, g.y)):
                return (
                    f"enter_elevator: goal ({g.x:.2f}, {g.y:.2f}) is not inside the car of "
                    f"elevator {eid!r}"
                )
        cost = _static_cost(ctrl, g.x, g.y)
    if cost >= LETHAL:
        if _raw_value(ctrl, g.x, g.y) < 0:
            return f"goal ({g.x:.2f}, {g.y:.2f}) is in unmapped space of floor {ctrl.floor_id!r}"
        return (
            f"goal ({g.x:.2f}, {g.y:.2f}) is inside an obstacle of the map of floor "
            f"{ctrl.floor_id!r}"
        )
    return ""


def normalise_goal(ctrl: Navigator, g: NavGoal) -> NavGoal:
    """Fill in what a mode implies: the elevator, and for enter_elevator the yaw facing the door."""
    if g.mode not in ELEVATOR_MODES:
        return g if g.floor_id else msgspec.structs.replace(g, floor_id=ctrl.floor_id)
    eid = elevator_for(ctrl, g)
    z = next(z for z in ctrl.maps.zones if z.elevator_id == eid)
    yaw = g.yaw
    if g.mode == "enter_elevator":
        strip = z.door_polygon
        n = (strip[3] - strip[0]) / max(np.linalg.norm(strip[3] - strip[0]), 1e-9)  # inward normal
        yaw = math.atan2(-n[1], -n[0])  # ends facing the door, ready to drive out
    return msgspec.structs.replace(g, floor_id=ctrl.floor_id, elevator_id=eid, yaw=yaw)


def speed_factor(ctrl: Navigator, pose) -> float:
    c = ctrl.cfg.controller
    f = 1.0
    if len(ctrl.people):
        d = float(np.min(np.hypot(ctrl.people[:, 0] - pose[0], ctrl.people[:, 1] - pose[1])))
        if d < c.people_slow_radius_m:
            near = max(c.people_slow_radius_m - 0.8, 0.1)
            f = min(
                f, c.people_speed_factor + (1 - c.people_speed_factor) * max(d - 0.8, 0.0) / near
            )
    if any(
        point_in_convex(grow(z.car_polygon, c.elevator_zone_margin_m), pose[:2])
        for z in ctrl.maps.zones
    ):
        f = min(f, c.elevator_speed_factor)
    if ctrl.goal is not None and ctrl.goal.mode == "precise":
        f = min(f, c.precise_speed_factor)
    return f
