"""nav on a busy machine and after a planner restart: the speed limit follows the age of its
inputs, a goal whose lease is not renewed stops, a restarted nav starts from its saved pose."""

from __future__ import annotations

import numpy as np
import pytest

from services.nav.config import NavConfig
from services.nav.core_freshness import FreshnessParams, speed_limit
from services.nav.node import NavNode
from services.nav.pose_file import load_pose, save_pose
from shared import keys
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.msgs import (
    Header,
    LaserScan,
    NavGoal,
    Odometry,
    PeopleTracks,
    Pose2D,
    PoseEstimate,
    TaskStatus,
)
from tests.nav.test_node import R, ask

P = FreshnessParams()


def test_speed_limit_falls_with_the_stalest_input_and_stops_beyond_its_stop_age():
    assert (
        speed_limit(0.05, 0.02, 0.1, P).factor == 1.0
        and speed_limit(0.05, 0.02, 0.1, P).reason == ""
    )
    mid = (P.scan_fresh_s + P.scan_stop_s) / 2
    lim = speed_limit(mid, 0.02, 0.1, P)
    assert lim.factor == pytest.approx(1 - (1 - P.min_factor) / 2) and "scan" in lim.reason
    assert speed_limit(P.scan_stop_s + 0.1, 0.02, 0.1, P).factor == 0.0
    assert speed_limit(0.05, P.odom_stop_s + 0.1, 0.1, P).reason.startswith("odometry")
    assert speed_limit(None, 0.02, None, P).factor == 1.0  # inputs never heard are not watched
    assert (
        speed_limit(0.05, 0.02, P.people_stop_s + 1, P).factor == 0.0
    )  # a tracker that went quiet: stop


def _scan(stamp_ns: int) -> LaserScan:
    n = 1081
    return LaserScan(
        header=Header(stamp_ns, "laser", R),
        angle_min=-2.35,
        angle_increment=4.7 / (n - 1),
        range_min=0.05,
        range_max=30.0,
        ranges=np.full(n, 30.0, np.float32),
    )


def _driving(gdc_, lease_s=0.0):
    b, grid = gdc_
    net = InMemoryBus.Network()
    bus, peer = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(10_000_000_000)
    node = NavNode(bus, NavConfig(), R, b, clock)
    node.activate()
    x, y, yaw = b.floor("3").locations["200"]
    peer.publish(
        keys.odom(R), Odometry(header=Header(clock.t, "odom", R), pose=Pose2D(0.0, 0.0, 0.0))
    )
    peer.publish(
        keys.nav_initial_pose(R),
        PoseEstimate(
            floor_id="3",
            pose=Pose2D(x, y, yaw),
            covariance=list(np.diag([0.01, 0.01, 0.003]).ravel()),
        ),
    )
    peer.publish(keys.robot_map(R), grid)
    peer.publish(keys.people(R), PeopleTracks(header=Header(clock.t, "3/map", R), floor_id="3"))
    peer.publish(keys.scan(R), _scan(clock.t))
    node.step()
    rep = ask(peer, NavGoal(goal_id="g", floor_id="3", x=-1.05, y=-12.3, lease_s=lease_s))
    assert rep.accepted, rep.reason
    return node, peer, clock


def _feed(peer, clock, people=True):
    peer.publish(
        keys.odom(R), Odometry(header=Header(clock.t, "odom", R), pose=Pose2D(0.0, 0.0, 0.0))
    )
    peer.publish(keys.scan(R), _scan(clock.t))
    if people:
        peer.publish(keys.people(R), PeopleTracks(header=Header(clock.t, "3/map", R), floor_id="3"))


def test_stale_scans_stop_the_robot_keep_the_goal_and_say_so_in_health(gdc):
    node, peer, clock = _driving(gdc)
    for _ in range(5):
        clock.advance(0.1)
        _feed(peer, clock)
        node.step()
    assert node.ctrl.limit.factor == 1.0 and node.ctrl.state == "active"
    clock.advance(2.0)  # nothing for 2 s: the drivers hang, or the machine is starved
    node.step()
    node.tick()
    assert node.ctrl.limit.factor == 0.0 and node.ctrl.state == "active"
    tw = [m for k, m in node.node.bus.published if k == keys.cmd_vel(R)]
    from shared.codec import decode
    from shared.msgs import Twist

    assert decode(tw[-1], Twist).linear_mps == 0.0
    node.node.tick(force=True)
    assert node.node.stats.status == "degraded" and "s old: stopped" in node.node.stats.detail


def test_a_goal_whose_lease_is_not_renewed_is_canceled_with_the_reason(gdc):
    node, peer, clock = _driving(gdc, lease_s=1.0)
    for _ in range(8):  # the planner names the goal in its status: the lease is renewed
        clock.advance(0.25)
        _feed(peer, clock)
        peer.publish(keys.task_status(R), TaskStatus(nav_goal_id="g"))
        node.step()
    assert node.ctrl.state == "active"
    for _ in range(6):  # the planner went silent (killed)
        clock.advance(0.25)
        _feed(peer, clock)
        node.step()
    assert node.ctrl.state == "canceled" and "goal lease expired" in node.ctrl.reason


def test_time_nav_did_not_step_through_does_not_count_against_the_lease(gdc):
    """nav stood still 5 s (starved, or its clock stopped): the planner's status that comes
    right after is in time; without it the lease runs out after its own 1 s of stepping."""
    node, peer, clock = _driving(gdc, lease_s=1.0)
    peer.publish(keys.task_status(R), TaskStatus(nav_goal_id="g"))
    node.step()
    clock.advance(5.0)
    _feed(peer, clock)
    node.step()
    assert node.ctrl.state == "active"
    peer.publish(keys.task_status(R), TaskStatus(nav_goal_id="g"))
    clock.advance(0.2)
    node.step()
    for _ in range(6):
        clock.advance(0.25)
        _feed(peer, clock)
        node.step()
    assert node.ctrl.state == "canceled" and "goal lease expired" in node.ctrl.reason


def test_a_restarted_nav_starts_from_its_saved_pose(gdc, tmp_path):
    b, grid = gdc
    f = tmp_path / "nav_r1.json"
    save_pose(
        f,
        PoseEstimate(
            floor_id="3",
            pose=Pose2D(-1.0, -12.0, 0.5),
            covariance=list(np.diag([0.01] * 3).ravel()),
        ),
    )
    got = load_pose(f, 60.0)
    assert got.estimate.floor_id == "3" and got.estimate.pose.as_tuple() == (-1.0, -12.0, 0.5)
    assert got.odom is None and 0.0 <= got.age_s < 5.0
    assert load_pose(f, -1.0) is None  # too old
    net = InMemoryBus.Network()
    node = NavNode(
        InMemoryBus(net),
        NavConfig(initial_floor="3", initial_location="200"),
        R,
        b,
        ManualClock(1),
        pose_file=f,
    )
    node.activate()
    InMemoryBus(net).publish(keys.robot_map(R), grid)
    node.step()
    (x, y, _), *_ = node.ctrl.amcl.estimate()
    assert (
        abs(x + 1.0) < 0.5 and abs(y + 12.0) < 0.5
    )  # not location 200, where the deployment started it
    # the robot may have moved since the pose was saved (no odometry in the file to tell how
    # far): the cloud is spread and will settle on scans standing still
    assert node.ctrl.amcl.nomotion_updates == NavConfig().restart_settle_updates
    assert np.std(node.ctrl.amcl.poses[:, 0]) > 0.3
    f.write_text("{not json")
    assert load_pose(f, 60.0) is None


def _restarted(gdc, tmp_path, odom_then, odom_now) -> NavNode:
    """A nav restarted from a pose saved at odometry pose ``odom_then``; the base's first
    odometry after the restart says ``odom_now``."""
    b, grid = gdc
    f = tmp_path / "nav_r1.json"
    est = PoseEstimate(
        floor_id="3", pose=Pose2D(-1.0, -12.0, 0.5), covariance=list(np.diag([1e-4] * 3).ravel())
    )
    save_pose(f, est, odom_then)
    assert load_pose(f, 60.0).odom == odom_then
    net = InMemoryBus.Network()
    node = NavNode(
        InMemoryBus(net), NavConfig(initial_floor="3"), R, b, ManualClock(1), pose_file=f
    )
    node.activate()
    peer = InMemoryBus(net)
    peer.publish(keys.robot_map(R), grid)
    peer.publish(keys.odom(R), Odometry(header=Header(1, "odom", R), pose=Pose2D(*odom_now)))
    node.step()
    return node


def test_a_restarted_nav_carries_its_saved_pose_forward_by_the_odometry_since(gdc, tmp_path):
    """bench faults seed 304: nav killed at 0.6 m/s, the base coasted 0.15 m on; restarted
    from the pose saved before, the widely spread cloud settled 15 cm off in an office and no
    goal was connected. The odometry ran on while nav was down: it says how far."""
    node = _restarted(gdc, tmp_path, (10.0, 2.0, 0.0), (10.5, 2.0, 0.0))  # 0.5 m straight on
    (x, y, yaw), *_ = node.ctrl.amcl.estimate()
    assert x == pytest.approx(-1.0 + 0.5 * np.cos(0.5), abs=0.05)
    assert y == pytest.approx(-12.0 + 0.5 * np.sin(0.5), abs=0.05)
    assert np.std(node.ctrl.amcl.poses[:, 0]) < 0.1  # odometry's slip, not "anywhere near"
    assert node.ctrl.amcl.nomotion_updates == NavConfig().restart_settle_updates


def test_odometry_that_jumped_while_nav_was_down_is_not_believed(gdc, tmp_path):
    """20 m in a few seconds: the base restarted too (its odometry began again elsewhere)."""
    node = _restarted(gdc, tmp_path, (10.0, 2.0, 0.0), (-10.0, 2.0, 0.0))
    (x, y, _), *_ = node.ctrl.amcl.estimate()
    assert abs(x + 1.0) < 0.5 and abs(y + 12.0) < 0.5  # about the saved pose, widely spread
    assert np.std(node.ctrl.amcl.poses[:, 0]) > 0.3
