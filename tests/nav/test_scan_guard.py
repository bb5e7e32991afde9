"""The lidar points kept round the robot for the safety stop: carried by odometry, remembered in
the scanner's blind sector for a while, replaced where the scanner sees; and the safety stop
keeps off them when the costmap, placed by a pose estimate a few cm off, says there is room."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.nav.config import NavConfig
from services.nav.controller import TebController
from services.nav.core_scan_guard import ScanGuard, ScanGuardParams
from shared.distance_field import DistanceField

MOUNT = (0.2, 0.0, 0.0)
ANGLES = np.linspace(-math.radians(135), math.radians(135), 1081)


def scan_of_segment(odom, a, b, angles=ANGLES, mount=MOUNT) -> np.ndarray:
    """Ranges from the scanner on a robot at odometry pose ``odom`` to the segment a-b (inf
    where a beam misses it)."""
    x, y, yaw = odom
    sx = x + math.cos(yaw) * mount[0]
    sy = y + math.sin(yaw) * mount[0]
    d = np.column_stack([np.cos(yaw + angles), np.sin(yaw + angles)])
    (ax, ay), (bx, by) = a, b
    ex, ey = bx - ax, by - ay
    den = d[:, 0] * ey - d[:, 1] * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((ax - sx) * ey - (ay - sy) * ex) / den
        u = ((ax - sx) * d[:, 1] - (ay - sy) * d[:, 0]) / den
    return np.where((t > 0) & (u >= 0) & (u <= 1), t, np.inf)


def test_points_are_placed_relative_to_the_estimate_by_odometry():
    guard = ScanGuard()
    odom = (5.0, 5.0, 0.0)  # odometry's frame is not the map's
    guard.add_scan(odom, scan_of_segment(odom, (6.0, 4.0), (6.0, 6.0)), ANGLES, MOUNT, 0.05, 1)
    pts = guard.points((0.0, 0.0, math.pi / 2), odom)  # the estimate: map origin, facing +y
    assert len(pts) > 50
    # the wall 1 m ahead of the robot is 1 m ahead of the estimate, across it
    assert np.allclose(pts[:, 1], 1.0, atol=1e-9)
    assert np.all(np.abs(pts[:, 0]) <= 1.5)
    # the robot drove 0.5 m on: the same points are 0.5 m nearer
    on = (5.5, 5.0, 0.0)
    assert np.allclose(guard.points((0.0, 0.5, math.pi / 2), on)[:, 1], 1.0, atol=1e-9)


def test_the_blind_sector_remembers_for_a_while_and_the_view_replaces():
    guard = ScanGuard(ScanGuardParams(memory_s=5.0))
    odom = (0.0, 0.0, 0.0)
    wall = ((0.9, -1.0), (0.9, 1.0))
    guard.add_scan(odom, scan_of_segment(odom, *wall), ANGLES, MOUNT, 0.05, 0)
    n = len(guard.points(odom, odom))
    assert n > 100
    # turned round: the wall is behind, out of view; the new scan sees nothing
    back = (0.0, 0.0, math.pi)
    empty = np.full(len(ANGLES), np.inf)
    guard.add_scan(back, empty, ANGLES, MOUNT, 0.05, int(1e9))
    behind = guard.points(back, back)
    assert 0 < len(behind) <= n
    assert np.allclose(behind[:, 0], 0.9, atol=1e-9)  # still where the wall is, behind it
    guard.add_scan(back, empty, ANGLES, MOUNT, 0.05, int(5.5e9))  # seen 5.5 s ago: forgotten
    assert len(guard.points(back, back)) == 0
    # in view: a wall (or a person) no longer seen is gone at the next scan
    guard.add_scan(odom, scan_of_segment(odom, *wall), ANGLES, MOUNT, 0.05, int(6e9))
    guard.add_scan(odom, empty, ANGLES, MOUNT, 0.05, int(6.05e9))
    assert len(guard.points(odom, odom)) == 0


def test_far_and_bad_returns_are_not_kept():
    guard = ScanGuard(ScanGuardParams(range_m=1.5))
    odom = (0.0, 0.0, 0.0)
    r = scan_of_segment(odom, (3.0, -5.0), (3.0, 5.0))
    r[::7] = np.nan
    r[1::7] = 0.01  # below the minimum range
    guard.add_scan(odom, r, ANGLES, MOUNT, 0.05, 0)
    assert len(guard.points(odom, odom)) == 0


def _open_field() -> DistanceField:
    return DistanceField.from_mask(np.zeros((120, 160), bool), 0.05, (-4.0, -3.0))


def test_the_safety_stop_keeps_off_a_jamb_the_costmap_misplaces():
    """bench faults seed 313: leaving an office the pose estimate was 3.5 cm and 0.08 rad off;
    the costmap put the door jamb further than it was, the escape creep (backing and turning)
    swung a rear corner into it. The lidar's points are where the jamb is relative to the
    robot, and the safety stop keeps off them."""
    drv = TebController(NavConfig())
    field = _open_field()  # the costmap: nothing near (the jamb misplaced by the estimate)
    pose = (0.0, 0.0, 0.0)
    # a jamb 2 cm beside the rear half of the left side (the rear left corner at (-0.3, 0.3))
    jamb = np.array([[x, 0.32] for x in np.linspace(-0.35, -0.1, 6)])
    drv.scan_points = jamb
    assert drv.safe(pose, 0.08, 0.3, field)  # forwards, turning the back corner away: fine
    assert not drv.safe(pose, -0.08, -0.3, field)  # backing and turning the corner into it
    assert not drv.safe(pose, 0.0, -0.5, field)  # turning in place swings the back corner in
    drv.scan_points = np.zeros((0, 2))
    assert drv.safe(pose, -0.08, -0.3, field)  # without the points the costmap lets it go
    drv.scan_points = jamb
    v, w = drv.escape(pose, field)
    assert drv.safe(pose, v, w, field)


def test_points_touching_the_footprint_do_not_freeze_it():
    """A return within 1 cm of the footprint (noise on a wall it touches, a leg against the
    bumper) is left to the costmap's contact rule: driving on past the other points stays
    possible; a point 2 cm ahead stops it."""
    drv = TebController(NavConfig())
    drv.scan_points = np.array([[0.305, 0.0], [0.0, -0.36]])
    assert drv.safe((0.0, 0.0, 0.0), 0.1, 0.0, _open_field())
    drv.scan_points = np.array([[0.32, 0.0], [0.0, -0.36]])
    assert not drv.safe((0.0, 0.0, 0.0), 0.1, 0.0, _open_field())
    assert drv.safe((0.0, 0.0, 0.0), -0.1, 0.0, _open_field())  # away from it


def test_the_navigator_hands_its_scans_points_to_the_safety_stop(gdc_building):
    """Localised on floor 3 facing +x, a scan with a return 0.5 m ahead: after a step the
    controller holds that point, relative to the estimate."""
    from shared.building import load_building
    from shared.msgs import LaserScan
    from shared.msgs.base import Header, Pose2D
    from tests.nav.test_controller_floor import localised

    nav = localised(load_building(gdc_building), (-4.775, -5.0, 0.0))
    n = 181
    ranges = np.full(n, np.inf, np.float32)
    ranges[n // 2] = 0.3  # straight ahead of the scanner at +0.2 m: 0.5 m ahead of the centre
    nav.on_scan(
        LaserScan(
            header=Header(1, "laser", "r1"),
            angle_min=-math.pi / 2,
            angle_increment=math.pi / (n - 1),
            range_min=0.05,
            range_max=30.0,
            ranges=ranges,
            mount=Pose2D(*MOUNT),
        )
    )
    nav.step(2)
    x, y, yaw = nav.pose()
    pts = nav.driver.scan_points
    assert pts.shape == (1, 2)
    assert pts[0] == pytest.approx((x + 0.5 * math.cos(yaw), y + 0.5 * math.sin(yaw)), abs=1e-6)
