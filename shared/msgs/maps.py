"""Occupancy grids and floor transforms served by map_mux."""

from __future__ import annotations

import msgspec
import numpy as np

from shared.msgs.base import Message, Pose2D


class OccupancyGrid(Message, frozen=True, tag="OccupancyGrid/1"):
    """ROS-style grid: int8 cells, -1 unknown, 0 free .. 100 occupied; row 0 is the bottom (y = origin.y).

    ``data`` has shape (height, width); cell (r, c) covers x in origin.x + c*res .. + res.
    Large grids are compressed on the wire by the codec.
    """

    building: str = ""
    floor_id: str = ""
    resolution_m: float = 0.05
    origin: Pose2D = Pose2D()
    data: np.ndarray = msgspec.field(default_factory=lambda: np.zeros((0, 0), np.int8))
    version: int = 0  # bumps whenever map_mux serves a changed map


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
