"""Synthetic sensor data for people_tracker tests: scans of leg circles, poses, frames."""

from __future__ import annotations

import math

import cv2
import numpy as np

from services.hw_bridge.raycast import cast_circles
from shared.msgs import Header, LaserScan, Pose2D, PoseEstimate, RGBDFrame

N_BEAMS = 1081
ANGLE_MIN = -0.75 * math.pi
INC = 1.5 * math.pi / (N_BEAMS - 1)


def leg_circles(people_xy, heading: float = 0.0):
    c = []
    for x, y in people_xy:
        for s in (-1, 1):
            c.append((x - s * 0.11 * math.sin(heading), y + s * 0.11 * math.cos(heading)))
    return np.array(c).reshape(-1, 2), np.full(len(c), 0.06)


def scan_msg(
    robot: str, stamp_ns: int, pose: tuple[float, float, float], people_xy, rng=None
) -> LaserScan:
    """A scan from ``pose`` (map frame) of people's legs (map frame); laser at the base origin."""
    x, y, yaw = pose
    ang = ANGLE_MIN + INC * np.arange(N_BEAMS)
    c, r = leg_circles(people_xy)
    rng_m, _ = cast_circles(c, r, x, y, ang + yaw, 12.0)
    if rng is not None:
        rng_m = rng_m + rng.normal(0, 0.01, rng_m.shape)
    return LaserScan(
        header=Header(stamp_ns, "laser", robot),
        angle_min=ANGLE_MIN,
        angle_increment=INC,
        range_min=0.05,
        range_max=12.0,
        ranges=rng_m.astype(np.float32),
    )


def pose_msg(
    robot: str, stamp_ns: int, floor: str, pose: tuple[float, float, float]
) -> PoseEstimate:
    return PoseEstimate(
        header=Header(stamp_ns, f"{floor}/map", robot),
        floor_id=floor,
        pose=Pose2D(*pose),
        converged=True,
    )


def rgbd_msg(
    robot: str,
    stamp_ns: int,
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    intr,
    mount_height_m: float = 1.0,
) -> RGBDFrame:
    ok, jpg = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90]
    )
    assert ok
    fx, fy, cx, cy = intr
    return RGBDFrame(
        header=Header(stamp_ns, "camera", robot),
        width=rgb.shape[1],
        height=rgb.shape[0],
        rgb_jpeg=jpg.tobytes(),
        depth_mm=depth_mm,
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        mount_height_m=mount_height_m,
    )
