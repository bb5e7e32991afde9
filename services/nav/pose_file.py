"""nav's last pose on disk: a restarted nav (supervisord brings it back within a second) goes
on from where the robot is instead of its deployment's start pose. Written atomically about
once a second, with the odometry pose the estimate was at (the base's odometry runs on while nav
is down: the restarted nav carries the saved pose forward by it); read at start when it is
younger than ``MAX_POSE_FILE_AGE_S`` (wall clock: a file from an earlier run of the deployment
is not the robot's pose now)."""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

from shared.msgs import Pose2D, PoseEstimate

log = logging.getLogger("liftnav.nav")
MAX_POSE_FILE_AGE_S = 120.0


@dataclass(frozen=True)
class SavedPose:
    estimate: PoseEstimate
    odom: tuple[float, float, float] | None  # the odometry pose the estimate was at
    age_s: float  # wall-clock seconds since it was saved


def save_pose(path: Path, est, odom: tuple[float, float, float] | None = None) -> None:
    data = {
        "floor_id": est.floor_id,
        "pose": list(est.pose.as_tuple()),
        "covariance": list(est.covariance),
        "wall_time_s": time.time(),
    }
    if odom is not None:
        data["odom"] = [float(v) for v in odom]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)
    except OSError as exc:
        log.warning("cannot save the pose to %s: %s", path, exc)


def load_pose(path: Path, max_age_s: float) -> SavedPose | None:
    """The saved pose, or None (no file, too old, unreadable: said once in the log)."""
    try:
        data = json.loads(path.read_text())
        age_s = time.time() - float(data["wall_time_s"])
        if age_s > max_age_s:
            return None
        x, y, yaw = (float(v) for v in data["pose"])
        cov = [float(v) for v in data["covariance"]]
        if len(cov) != 9:
            raise ValueError("covariance needs 9 values")
        odom = data.get("odom")
        if odom is not None:
            ox, oy, oyaw = (float(v) for v in odom)
            odom = (ox, oy, oyaw)
        est = PoseEstimate(floor_id=str(data["floor_id"]), pose=Pose2D(x, y, yaw), covariance=cov)
        return SavedPose(est, odom, max(age_s, 0.0))
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("saved pose %s not used: %s", path, exc)
        return None
