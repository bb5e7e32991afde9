"""A small synthetic Open-RMF building with known answers, for the tests and ``liftnav bench rmf``.

Two levels of one 20 m x 20 m room. L1 (elevation 0) is drawn at 0.02 m/px; L2 (elevation 4) at
0.025 m/px in a frame turned and shifted against L1's: ``p_L1 = L2_TO_L1(p_L2)``. One lift
(2.0 x 1.6 m, yaw pi, given in L1's pixels) opens south onto the room on both levels; three
named fiducials mark the same points on both. Every point is first placed in L1's metric frame
(``*_L1`` below) and then drawn into each level's pixels, so the importer's answers are known.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from shared.geometry import SE2

L2_TO_L1 = SE2(-8.0, 3.0, 0.3)  # L2's metric frame -> L1's
SCALE_M_PER_PX = {"L1": 0.02, "L2": 0.025}
ROOM_L1 = [(1.0, -1.0), (21.0, -1.0), (21.0, -21.0), (1.0, -21.0)]
FIDUCIALS_L1 = {"f1": (3.0, -3.0), "f2": (19.0, -6.0), "f3": (8.0, -19.0)}
LIFT_CENTRE_L1, LIFT_YAW = (11.0, -4.0), math.pi
LIFT_W_M, LIFT_D_M, DOOR_W_M = 2.0, 1.6, 1.0
# the landing door: on the cabin's front edge pushed out by the 5 cm cabin-shaft gap
DOOR_LEFT_L1, DOOR_RIGHT_L1 = (10.5, -4.85), (11.5, -4.85)
LOCATIONS_L1 = {"L1": {"desk": (5.0, -15.0), "spot": (11.0, -7.0)}, "L2": {"goal": (15.0, -17.0)}}
SPOT_YAW = -1.5708  # the yaw parameter of L1's "spot"; the others face along their lane (+y in L1)


def to_level(level: str, p_l1: tuple[float, float]) -> tuple[float, float]:
    """An L1 metric point in ``level``'s metric frame."""
    if level == "L1":
        return p_l1
    q = L2_TO_L1.inverse().apply(np.array(p_l1, float))
    return float(q[0]), float(q[1])


def _px(level: str, p_l1: tuple[float, float]) -> list[float]:
    x, y = to_level(level, p_l1)
    s = SCALE_M_PER_PX[level]
    return [round(x / s, 6), round(-y / s, 6)]


def _level(level: str, elevation_m: float, walls: bool, fiducials: bool) -> dict:
    s = SCALE_M_PER_PX[level]
    verts: list[list] = [[0.0, 0.0, 0.0, ""], [100.0, 0.0, 0.0, ""]]  # the measurement: 100 px
    verts += [[*_px(level, p), 0.0, ""] for p in ROOM_L1]  # 2..5
    lanes = []
    for name, p in LOCATIONS_L1[level].items():
        params = {"yaw": [3, SPOT_YAW]} if name == "spot" else {}
        verts.append([*_px(level, p), 0.0, name, params])
        if name != "spot":  # a lane north to an unnamed waypoint: the location faces +y (in L1)
            verts.append([*_px(level, (p[0], p[1] + 5.0)), 0.0, ""])
            lanes.append([len(verts) - 2, len(verts) - 1, {"bidirectional": [4, True]}])
    room = [2, 3, 4, 5]
    out: dict = {
        "elevation": elevation_m,
        "drawing": {"filename": f"{level}.png"},
        "vertices": verts,
        "measurements": [[0, 1, {"distance": [3, 100 * s]}]],
        "floors": [{"parameters": {}, "vertices": room}],
        "lanes": lanes,
        "walls": [[room[i], room[(i + 1) % 4], {}] for i in range(4)] if walls else [],
    }
    if fiducials:
        out["fiducials"] = [[*_px(level, p), name] for name, p in FIDUCIALS_L1.items()]
    return out


def write_synthetic(
    path: str | Path,
    *,
    l2_walls: bool = True,
    l2_fiducials: bool = True,
    second_lift_in_shaft: bool = False,
) -> Path:
    """Write the synthetic ``.building.yaml``; variants leave out L2's walls or fiducials, or put
    a second lift into the first one's shaft."""
    path = Path(path)
    lift = {
        "x": _px("L1", LIFT_CENTRE_L1)[0],
        "y": _px("L1", LIFT_CENTRE_L1)[1],
        "yaw": LIFT_YAW,
        "width": LIFT_W_M,
        "depth": LIFT_D_M,
        "reference_floor_name": "L1",
        "doors": {
            "door": {
                "door_type": 2,
                "motion_axis_orientation": 0,
                "width": DOOR_W_M,
                "x": 0.0,
                "y": 0.88,
            }
        },
        "level_doors": {"L1": ["door"], "L2": ["door"]},
        "plugins": True,
    }
    lifts = {"lift1": lift}
    if second_lift_in_shaft:
        lifts["lift2"] = {**lift, "x": lift["x"] + 20.0}  # 0.4 m beside lift1: the cabins overlap
    doc = {
        "name": "synth",
        "coordinate_system": "reference_image",
        "levels": {
            "L1": _level("L1", 0.0, True, True),
            "L2": _level("L2", 4.0, l2_walls, l2_fiducials),
        },
        "lifts": lifts,
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100))
    return path
