"""Sensor messages published by hw_bridge: lidar, odometry, barometer, RGBD camera."""

from __future__ import annotations

import msgspec
import numpy as np

from shared.msgs.base import Message, Pose2D


class LaserScan(Message, frozen=True, tag="LaserScan/1"):
    """A planar scan in the ``laser`` frame. ``ranges`` float32 [m]; inf or NaN = no return."""

    angle_min: float = 0.0  # [rad]
    angle_increment: float = 0.0  # [rad]
    range_min: float = 0.0  # [m]
    range_max: float = 0.0  # [m]
    ranges: np.ndarray = msgspec.field(default_factory=lambda: np.zeros(0, np.float32))
    # Laser pose in the robot base frame (x, y [m], yaw [rad]).
    mount: Pose2D = Pose2D()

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
