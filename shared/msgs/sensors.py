"""Sensor messages published by hw_bridge: lidar, odometry, barometer, RGBD camera."""

from __future__ import annotations

import math
from typing import ClassVar

import msgspec
import numpy as np

from shared.msgs.base import Message, Pose2D
from shared.msgs.rules import array, at_least, nonempty, positive, where

_TURN = 2 * math.pi + 1e-6


class LaserScan(Message, frozen=True, tag="LaserScan/1"):
    """A planar scan in the ``laser`` frame. ``ranges`` float32 [m]; inf or NaN = no return."""

    angle_min: float = 0.0  # [rad]
    angle_increment: float = 0.0  # [rad]
    range_min: float = 0.0  # [m]
    range_max: float = 0.0  # [m]
    ranges: np.ndarray = msgspec.field(default_factory=lambda: np.zeros(0, np.float32))
    # Laser pose in the robot base frame (x, y [m], yaw [rad]).
    mount: Pose2D = Pose2D()

    RULES: ClassVar[tuple] = (
        where("angle_increment", "must not be 0", lambda m: m.angle_increment != 0),
        *at_least(0.0, "range_min"),
        where("range_max", "must be > range_min", lambda m: m.range_max > m.range_min),
        array("ranges", 1, "f"),
        where(
            "ranges",
            "span more than one turn (len(ranges) x |angle_increment| > 2 pi)",
            lambda m: abs(m.angle_increment) * max(len(m.ranges) - 1, 0) <= _TURN,
        ),
    )

    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))


class Odometry(Message, frozen=True, tag="Odometry/1"):
    """Wheel odometry: pose in the ``odom`` frame and body velocities."""

    pose: Pose2D = Pose2D()
    linear_mps: float = 0.0
    angular_rps: float = 0.0


class Pressure(Message, frozen=True, tag="Pressure/1"):
    """Barometer reading [Pa], with its noise variance [Pa^2] and temperature [degC]."""

    pressure_pa: float = 0.0
    variance_pa2: float = 0.0
    temperature_c: float = 20.0

    RULES: ClassVar[tuple] = (*positive("pressure_pa"), *at_least(0.0, "variance_pa2"))


class RGBDFrame(Message, frozen=True, tag="RGBDFrame/1"):
    """A camera frame: JPEG colour, depth in millimetres (uint16, 0 = no depth), pinhole intrinsics.

    ``mount`` is the camera pose in the base frame; the optical axis looks along its +x.
    """

    width: int = 0
    height: int = 0
    rgb_jpeg: bytes = b""
    depth_mm: np.ndarray = msgspec.field(default_factory=lambda: np.zeros((0, 0), np.uint16))
    fx: float = 0.0
    fy: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    mount: Pose2D = Pose2D()
    mount_height_m: float = 1.0

    MAX_BYTES: ClassVar[int] = 16 << 20  # 1280 x 720 depth (1.8 MB) and its JPEG, with room
    RULES: ClassVar[tuple] = (
        *positive("width", "height", "fx", "fy"),
        *nonempty("rgb_jpeg"),
        array("depth_mm", 2, "u", lambda m: (m.height, m.width) if m.depth_mm.size else None),
        where(
            "depth_mm",
            "dtype must be uint16 (millimetres)",
            lambda m: m.depth_mm.dtype.itemsize == 2,
        ),
    )
