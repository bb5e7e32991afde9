"""The robot's map pose at a scan's stamp, from the last localisation pose and wheel odometry.

nav publishes its pose a few times a second, the lidar scans faster. A robot turning at 1 rad/s
has turned 0.15 rad between a pose and the scans read against it: at a door 2.5 m away that is
0.4 m, more than the door thickness of eq. (4), and a closed door reads "open" (run 107 of the
mission bench: the lobby's other doors flickered open, and the planner switched cars back and
forth). As TF does with map -> odom, the pose is carried to the scan's stamp by the odometry
moved between the two stamps.
"""

from __future__ import annotations

import bisect
import math

from shared.geometry import SE2

MAX_EXTRAPOLATE_NS = 100_000_000  # a stamp this far past the newest odometry still takes the newest


class OdomHistory:
    """Odometry poses of the last ``window_s`` seconds, looked up at any stamp inside them."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_ns = int(window_s * 1e9)
        self._stamps: list[int] = []
        self._poses: list[tuple[float, float, float]] = []

    def add(self, stamp_ns: int, pose: tuple[float, float, float]) -> None:
        if self._stamps and stamp_ns <= self._stamps[-1]:
            if stamp_ns < self._stamps[-1] - self.window_ns:
                self.clear()  # the clock went back (a restarted simulator): start over
            else:
                return  # out of order or repeated
        self._stamps.append(stamp_ns)
        self._poses.append(pose)
        cut = bisect.bisect_left(self._stamps, stamp_ns - self.window_ns)
        if cut:
            del self._stamps[:cut], self._poses[:cut]

    def clear(self) -> None:
        self._stamps.clear()
        self._poses.clear()

    def at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The odometry pose at ``stamp_ns`` (linear between neighbours); None outside the history."""
        s = self._stamps
        if not s or stamp_ns < s[0] or stamp_ns > s[-1] + MAX_EXTRAPOLATE_NS:
            return None
        i = bisect.bisect_left(s, stamp_ns)
        if i >= len(s):
            return self._poses[-1]
        if s[i] == stamp_ns or i == 0:
            return self._poses[i]
        (x0, y0, a0), (x1, y1, a1) = self._poses[i - 1], self._poses[i]
        f = (stamp_ns - s[i - 1]) / (s[i] - s[i - 1])
        da = math.atan2(math.sin(a1 - a0), math.cos(a1 - a0))
        return (x0 + f * (x1 - x0), y0 + f * (y1 - y0), a0 + f * da)


def pose_at(pose: tuple[float, float, float], pose_stamp_ns: int, scan_stamp_ns: int, odom: OdomHistory) -> tuple[float, float, float]:
    """``pose`` (map frame, at ``pose_stamp_ns``) moved by the odometry to ``scan_stamp_ns``;
    unchanged when the odometry does not cover both stamps."""
    if not pose_stamp_ns or not scan_stamp_ns or pose_stamp_ns == scan_stamp_ns:
        return pose
    o1, o2 = odom.at(pose_stamp_ns), odom.at(scan_stamp_ns)
    if o1 is None or o2 is None:
        return pose
    p = SE2(*pose) @ SE2(*o1).inverse() @ SE2(*o2)
    return (p.x, p.y, p.yaw)
