"""What a car door's sensors see at a stop: the light curtain (beams across the opening on the
door line), bodies standing in the panels' way (a nudging door stops at them), and the approach
sensor (a robot moving up to the door holds it, as a person walking up to it does)."""

from __future__ import annotations

import math

from services.hw_bridge.core_people import Person
from services.hw_bridge.core_robot import RobotState
from services.hw_bridge.core_sim_floor import CarStop

APPROACH_HOLD_M = (
    1.5  # door approach sensor: a moving robot this close in front holds the door open
)
CURTAIN_M = 0.05  # the light curtain's beams: this far either side of the door line


def doorway_bodies(
    stop: CarStop, people: list[Person], robots: list[RobotState], radius_m: float
) -> tuple[bool, float]:
    """(light curtain broken, the opening (0..1) the bodies in the panels' way keep) at this door;
    people are discs of ``radius_m``, robots their footprint's box in the car frame."""
    half = stop.door.width_m / 2
    blocked, keep = False, 0.0
    for p in people:
        d, lat = stop.to_car(p.x, p.y)
        if abs(d) < radius_m + CURTAIN_M and abs(lat) < half + 0.1:
            blocked = True
        if abs(d) < radius_m and abs(lat) - radius_m < half:
            keep = max(keep, (abs(lat) + radius_m) / half)
    for st in robots:
        d, lat = stop.to_car(st.x, st.y)
        rel = st.yaw - stop.frame.yaw
        hl, hw = st.params.length_m / 2, st.params.width_m / 2
        ext_d = hl * abs(math.cos(rel)) + hw * abs(math.sin(rel))
        ext_l = hl * abs(math.sin(rel)) + hw * abs(math.cos(rel))
        lo, hi = lat - ext_l, lat + ext_l
        if abs(d) < ext_d + CURTAIN_M and lo < half + 0.1 and hi > -half - 0.1:
            blocked = True
        if abs(d) < ext_d and lo < half and hi > -half:
            keep = max(keep, max(abs(lo), abs(hi)) / half)
    return blocked, min(keep, 1.0)


def robot_approaching(stop: CarStop, robots: list[RobotState]) -> bool:
    """A robot close in front of the door and moving: the door's approach sensor keeps it open."""
    for st in robots:
        if abs(st.v) > 0.02:
            d, lat = stop.to_car(st.x, st.y)
            if -APPROACH_HOLD_M < d < 0.5 and abs(lat) < stop.door.width_m / 2 + 0.5:
                return True
    return False
