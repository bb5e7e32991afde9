"""A transform buffer over decoded foxglove.FrameTransforms, as Foxglove's 3D panel resolves frames:
per child frame the transform with the latest timestamp not after the time asked."""

from __future__ import annotations

import bisect
import math
from collections import defaultdict

import numpy as np


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class TfTree:
    def __init__(self, messages) -> None:
        self._by_child: dict[str, list[tuple[int, str, np.ndarray]]] = defaultdict(list)
        for msg in messages:
            for tf in msg.transforms:
                t = tf.timestamp.seconds * 1_000_000_000 + tf.timestamp.nanos
                m = np.eye(4)
                m[:3, :3] = _quat_matrix(tf.rotation)
                m[:3, 3] = (tf.translation.x, tf.translation.y, tf.translation.z)
                self._by_child[tf.child_frame_id].append((t, tf.parent_frame_id, m))
        for v in self._by_child.values():
            v.sort(key=lambda e: e[0])
        self._times = {c: [e[0] for e in v] for c, v in self._by_child.items()}

    def parent_at(self, frame: str, t_ns: int) -> tuple[str, np.ndarray] | None:
        times = self._times.get(frame)
        if not times:
            return None
        i = bisect.bisect_right(times, t_ns)
        if i == 0:
            return None
        _, parent, m = self._by_child[frame][i - 1]
        return parent, m

    def root_and_pose(self, frame: str, t_ns: int) -> tuple[str, np.ndarray]:
        """The root of ``frame``'s tree at ``t_ns`` and the frame's 4x4 pose in it."""
        pose = np.eye(4)
        seen = {frame}
        while True:
            up = self.parent_at(frame, t_ns)
            if up is None:
                return frame, pose
            frame, m = up
            assert frame not in seen, f"transform cycle through {frame}"
            seen.add(frame)
            pose = m @ pose


def planar(pose: np.ndarray) -> tuple[float, float, float]:
    return float(pose[0, 3]), float(pose[1, 3]), math.atan2(pose[1, 0], pose[0, 0])
