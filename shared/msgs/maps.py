"""Occupancy grids and floor transforms served by map_mux."""

from __future__ import annotations

from typing import ClassVar

import msgspec
import numpy as np

from shared.msgs.base import Message, Pose2D
from shared.msgs.rules import array, key_ids, positive, where

# The largest grid any service takes: 4096 x 4096 cells (205 m square at 5 cm).
MAX_MAP_CELLS = 4096 * 4096


class OccupancyGrid(Message, frozen=True, tag="OccupancyGrid/1"):
    """ROS-style grid: int8 cells, -1 unknown, 0 free .. 100 occupied; row 0 is the bottom
    (y = origin.y).

    ``data`` has shape (height, width); cell (r, c) covers x in origin.x + c*res .. + res.
    Large grids are compressed on the wire by the codec.
    """

    building: str = ""
    floor_id: str = ""
    resolution_m: float = 0.05
    origin: Pose2D = Pose2D()
    data: np.ndarray = msgspec.field(default_factory=lambda: np.zeros((0, 0), np.int8))
    version: int = 0  # bumps whenever map_mux serves a changed map

    MAX_BYTES: ClassVar[int] = MAX_MAP_CELLS + (1 << 20)
    RULES: ClassVar[tuple] = (
        *positive("resolution_m"),
        *key_ids("floor_id"),
        *key_ids("building", optional=True),
        array("data", 2, "i"),
        where("data", "dtype must be int8", lambda m: m.data.dtype.itemsize == 1),
        where("data", f"more than {MAX_MAP_CELLS} cells", lambda m: m.data.size <= MAX_MAP_CELLS),
        where(
            "data",
            "cells must be -1 (unknown) or 0 .. 100",
            lambda m: m.data.size == 0 or (int(m.data.min()) >= -1 and int(m.data.max()) <= 100),
        ),
    )


class FloorTransform(Message, frozen=True, tag="FloorTransform/1"):
    """Rigid transform taking points in ``floor_id``'s frame into ``to_floor``'s frame.

    p_to = R(yaw) p_from + (x, y). ``rms_m`` is the alignment residual, ``method`` how it was found.
    """

    building: str = ""
    floor_id: str = ""
    to_floor: str = ""
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    rms_m: float = 0.0
    method: str = ""

    RULES: ClassVar[tuple] = (*key_ids("floor_id", "to_floor"), *key_ids("building", optional=True))
