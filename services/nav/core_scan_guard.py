"""The lidar's points round the robot, kept in the odometry frame, for the safety stop.

The costmap places obstacles by the pose estimate, a few cm and a few hundredths of a radian off
at times; beside a door jamb that is the whole gap. Points from the scans, carried along by
odometry (accurate over a few seconds), are where the obstacles are relative to the robot,
whatever the estimate's error. The scanner does not see behind itself (270 deg): what a scan
cannot see (the blind sector, or nearer than its minimum range) is remembered from earlier
scans for ``memory_s``; what it can see is what the newest scan shows, so a person who walked
away leaves nothing behind. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.geometry import SE2


@dataclass(frozen=True)
class ScanGuardParams:
    range_m: float = 1.5  # points further than this from the robot's centre are not kept
    memory_s: float = 5.0  # the blind sector keeps what earlier scans saw for this long
    blind_margin_rad: float = 0.05  # a point this near the field of view's edge counts as blind


def _compose(pose, local: np.ndarray) -> np.ndarray:
    """(N, 2) points given in the frame of ``pose`` (x, y, yaw), in the frame ``pose`` is in."""
    return SE2(*pose).apply(local)


def _relative(pose, points: np.ndarray) -> np.ndarray:
    """(N, 2) points of the frame ``pose`` is in, given in the frame of ``pose``."""
    return SE2(*pose).inverse().apply(points)


class ScanGuard:
    def __init__(self, params: ScanGuardParams = ScanGuardParams()) -> None:
        self.p = params
        self._odom_xy = np.zeros((0, 2))  # kept points, odometry frame
        self._seen_ns = np.zeros(0, dtype=np.int64)  # when each was last seen

    def clear(self) -> None:
        self._odom_xy = np.zeros((0, 2))
        self._seen_ns = np.zeros(0, dtype=np.int64)

    def add_scan(
        self,
        odom,
        ranges: np.ndarray,
        angles: np.ndarray,
        mount,
        range_min: float,
        stamp_ns: int,
    ) -> None:
        """A scan taken at the odometry pose ``odom``, from a scanner at ``mount`` (x, y, yaw in
        the base frame)."""
        ranges, angles = np.asarray(ranges, float), np.asarray(angles, float)
        sensor = _compose(odom, np.array([mount[:2]], float))[0]
        sensor_pose = (sensor[0], sensor[1], odom[2] + mount[2])
        ok = np.isfinite(ranges) & (ranges >= max(range_min, 0.01))
        r, a = ranges[ok], angles[ok]
        near = r <= self.p.range_m + math.hypot(mount[0], mount[1])
        local = np.column_stack([r[near] * np.cos(a[near]), r[near] * np.sin(a[near])])
        fresh = _compose(sensor_pose, local)
        kept = self._blind(sensor_pose, angles, range_min, stamp_ns)
        self._odom_xy = np.vstack([self._odom_xy[kept], fresh])
        self._seen_ns = np.concatenate(
            [self._seen_ns[kept], np.full(len(fresh), stamp_ns, dtype=np.int64)]
        )
        centre = np.asarray(odom[:2], float)
        inside = np.hypot(*(self._odom_xy - centre).T) <= self.p.range_m
        self._odom_xy, self._seen_ns = self._odom_xy[inside], self._seen_ns[inside]

    def _blind(self, sensor_pose, angles: np.ndarray, range_min: float, now_ns: int) -> np.ndarray:
        """Which kept points this scan could not have seen, and were seen recently enough."""
        if len(self._odom_xy) == 0 or len(angles) == 0:
            return np.zeros(len(self._odom_xy), dtype=bool)
        rel = _relative(sensor_pose, self._odom_xy)
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        lo, hi = float(np.min(angles)), float(np.max(angles))
        m = self.p.blind_margin_rad
        out_of_view = (bearing < lo + m) | (bearing > hi - m)
        too_near = np.hypot(rel[:, 0], rel[:, 1]) < max(range_min, 0.01) + 0.02
        recent = (now_ns - self._seen_ns) <= self.p.memory_s * 1e9
        return (out_of_view | too_near) & recent

    def points(self, pose, odom) -> np.ndarray:
        """The kept points (M, 2) in the frame of ``pose`` (the robot's pose estimate), placed
        relative to the robot as odometry says they are."""
        if len(self._odom_xy) == 0 or odom is None:
            return np.zeros((0, 2))
        return _compose(pose, _relative(odom, self._odom_xy))
