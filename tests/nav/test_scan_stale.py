"""nav stops the robot while the lidar is gone (issue 21's fault target, met by nav's input
freshness limit, ``core_freshness``): a goal in progress slows as the newest scan ages, stands
still once it is older than ``freshness.scan_stop_s`` while odometry keeps coming, and drives on
when scans return."""

from __future__ import annotations

import math

import numpy as np

from services.nav.config import NavConfig
from services.nav.navigator import Navigator
from shared.building import load_building
from shared.msgs import LaserScan, NavGoal, Odometry, PoseEstimate
from shared.msgs.base import Header, Pose2D
from tests.nav.test_controller_floor import grid_of

MS = 1_000_000


def _scan(stamp_ns: int) -> LaserScan:
    n = 181
    return LaserScan(
        header=Header(stamp_ns, "laser", "r1"),
        angle_min=-math.pi / 2,
        angle_increment=math.pi / (n - 1),
        range_min=0.05,
        range_max=30.0,
        ranges=np.full(n, np.inf, np.float32),
    )


def test_the_robot_stands_still_while_the_lidar_is_gone_and_drives_on_when_it_returns(gdc_building):
    b = load_building(gdc_building)
    nav = Navigator(NavConfig(), b, np.random.default_rng(0))
    t0 = 1000 * MS
    nav.on_odom(Odometry(header=Header(t0, "odom", "r1"), pose=Pose2D(0.0, 0.0, 0.0)))
    nav.on_initial_pose(
        PoseEstimate(
            floor_id="3",
            pose=Pose2D(-4.775, -5.0, 0.0),
            covariance=list(np.diag([1e-4, 1e-4, 1e-5]).ravel()),
        )
    )
    nav.on_map(grid_of(b, "3"))
    nav.on_scan(_scan(t0))
    rep = nav.handle_goal(
        NavGoal(goal_id="g", floor_id="3", x=-1.0, y=-5.0, yaw=0.0, tolerance_m=0.2), t0
    )
    assert rep.accepted, rep.reason

    def step(t_ns: int):
        nav.on_odom(
            Odometry(header=Header(t_ns, "odom", "r1"), pose=Pose2D(0.0, 0.0, 0.0))
        )  # the base keeps talking
        return nav.step(t_ns)

    fresh = [step(t0 + i * 100 * MS) for i in range(1, 3)]
    assert any(abs(r.v_mps) > 0 or abs(r.w_rps) > 0 for r in fresh)
    scan_stop_ms = int(nav.cfg.freshness.scan_stop_s * 1000)
    blind = [
        step(t0 + ms * MS) for ms in range(scan_stop_ms + 100, scan_stop_ms + 8000, 100)
    ]  # the lidar unplugged
    assert all(r.v_mps == 0.0 and r.w_rps == 0.0 for r in blind) and nav.state == "active"
    back = t0 + (scan_stop_ms + 8000) * MS
    nav.on_scan(_scan(back))
    assert step(back + 50 * MS).phase not in ("stale",) and nav.limit.factor > 0
