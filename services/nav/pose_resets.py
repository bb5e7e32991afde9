"""How the navigator resets its pose cloud: after a restart (the saved pose, carried forward by
the odometry since), on a goal refused for a walled-in start, and for the relocalize recovery.
A mixin of ``Navigator`` (its AMCL, config, maps and odometry)."""

from __future__ import annotations

import logging
import math

import msgspec
import numpy as np

from shared.geometry import SE2
from shared.msgs import PoseEstimate
from shared.msgs.base import Pose2D

log = logging.getLogger("liftnav.nav")
RESTART_MAX_SPEED_MPS = 1.5  # odometry moving faster than this while nav was down: not ours
REJECTION_RELOCALIZE_S = 10.0  # a goal refused for a walled-in start relocalises at most this often


class PoseResets:
    def on_restart_pose(
        self,
        msg: PoseEstimate,
        odom: tuple[float, float, float] | None = None,
        age_s: float = 0.0,
    ) -> str:
        """The pose saved before a restart, at odometry pose ``odom`` ``age_s`` ago. The base's
        odometry ran on meanwhile: once the first odometry comes the pose is carried forward by
        it (the cloud spread by ``restart_odom_sigma_*``, odometry's slip); without ``odom``, or
        odometry that moved further than the robot could have (a base restarted too), the robot
        may be anywhere near: the cloud is spread by ``restart_sigma_*``. Either settles on
        updates standing still."""
        if odom is None:
            return self._restart_spread(
                msg, self.cfg.restart_sigma_xy_m, self.cfg.restart_sigma_yaw_rad
            )
        self._restart = (msg, odom, age_s)
        if self.odom is not None:
            return self._apply_restart()
        return "pending (waiting for odometry)"

    def _apply_restart(self) -> str:
        msg, odom_then, age_s = self._restart
        self._restart = None
        c = self.cfg
        moved = SE2(*odom_then).inverse() @ SE2(*self.odom)
        if math.hypot(moved.x, moved.y) > RESTART_MAX_SPEED_MPS * (age_s + 2.0) + 0.2:
            return self._restart_spread(msg, c.restart_sigma_xy_m, c.restart_sigma_yaw_rad)
        now = SE2(*msg.pose.as_tuple()) @ moved
        carried = msgspec.structs.replace(msg, pose=Pose2D(now.x, now.y, now.yaw))
        return self._restart_spread(
            carried, c.restart_odom_sigma_xy_m, c.restart_odom_sigma_yaw_rad
        )

    def _restart_spread(self, msg: PoseEstimate, sigma_xy: float, sigma_yaw: float) -> str:
        cov = np.asarray(msg.covariance, float).reshape(3, 3) + np.diag(
            [sigma_xy**2] * 2 + [sigma_yaw**2]
        )
        self._settle_updates = self.cfg.restart_settle_updates
        spread = msgspec.structs.replace(msg, covariance=[float(v) for v in cov.ravel()])
        return self.on_initial_pose(spread)

    def _relocalize_after_rejection(self, reason: str, now_ns: int) -> bool:
        """A goal refused because the robot's start is walled in ("not connected", the start in
        an obstacle) is, standing in a hall or an office, most often a pose estimate a few cm off
        by a door (a nav restarted from its saved pose settled 15 cm off in bench faults seed
        304): re-spread the cloud about the estimate and clear what the lidar marked from it,
        so the planner's next try plans from a settled pose. At most once every
        ``REJECTION_RELOCALIZE_S``; not in a car, where the riders make the scan a poor fit."""
        walled_in = "not connected" in reason or reason.startswith("start (")
        if not walled_in or self.driver.in_car or self.maps is None or not self.localized:
            return False
        if self._rejection_relocalized_ns and (
            now_ns - self._rejection_relocalized_ns < REJECTION_RELOCALIZE_S * 1e9
        ):
            return False
        self._rejection_relocalized_ns = now_ns
        self._relocalize()
        self.maps.clear()
        log.info("goal refused (%s): relocalising", reason)
        return True

    def _relocalize(self) -> None:
        """Re-spread the particles about the estimate and let the scans settle them standing
        still."""
        r = self.cfg.recovery
        (x, y, yaw), _, _, _ = self.amcl.estimate()
        self.amcl.initialize(
            (x, y, yaw),
            np.diag(
                [r.relocalize_sigma_m**2, r.relocalize_sigma_m**2, r.relocalize_sigma_yaw_rad**2]
            ),
        )
        self.amcl.request_nomotion_update(r.relocalize_updates)
