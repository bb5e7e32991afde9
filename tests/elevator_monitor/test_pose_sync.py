"""Carrying the localisation pose to a scan's stamp with odometry (pure)."""

from __future__ import annotations

import math

import pytest

from services.elevator_monitor.core_pose_sync import OdomHistory, pose_at

MS = 1_000_000


def turning(history: OdomHistory, w_rps: float = 1.0, n: int = 21) -> None:
    for i in range(n):  # 50 Hz odometry of a robot turning in place at (1, 2)
        history.add(i * 20 * MS, (1.0, 2.0, w_rps * i * 0.02))


def test_interpolates_between_samples_and_wraps_yaw():
    h = OdomHistory()
    h.add(0, (0.0, 0.0, math.pi - 0.1))
    h.add(10 * MS, (1.0, 2.0, -math.pi + 0.1))
    x, y, yaw = h.at(5 * MS)
    assert (x, y) == pytest.approx((0.5, 1.0))
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 1e-9  # through pi, not through 0
    assert h.at(-1) is None and h.at(200 * MS) is None  # outside what it holds
    assert h.at(60 * MS) == (1.0, 2.0, -math.pi + 0.1)  # a little past the newest: the newest


def test_turning_robot_pose_is_rotated_to_the_scan_stamp():
    h = OdomHistory()
    turning(h)
    map_pose = (10.0, -3.0, 0.5)  # nav's estimate at t = 100 ms
    x, y, yaw = pose_at(map_pose, 100 * MS, 250 * MS, h)
    assert (x, y) == pytest.approx((10.0, -3.0), abs=1e-9)  # turning in place: no shift
    assert yaw == pytest.approx(0.5 + 0.15)


def test_translation_is_taken_in_the_robot_frame():
    h = OdomHistory()
    h.add(10 * MS, (5.0, 1.0, math.pi))  # odom frame heading -x
    h.add(110 * MS, (4.0, 1.0, math.pi))  # 1 m forward
    x, y, yaw = pose_at((0.0, 0.0, math.pi / 2), 10 * MS, 110 * MS, h)  # the map sees it heading +y
    assert (x, y, yaw) == pytest.approx((0.0, 1.0, math.pi / 2))


def test_without_odometry_for_both_stamps_the_pose_is_unchanged():
    h = OdomHistory()
    assert pose_at((1.0, 2.0, 0.3), 0, 50 * MS, h) == (1.0, 2.0, 0.3)
    turning(h)
    assert pose_at((1.0, 2.0, 0.3), 900 * MS, 950 * MS, h) == (1.0, 2.0, 0.3)  # odometry stopped long ago
    assert pose_at((1.0, 2.0, 0.3), 0, 0, h) == (1.0, 2.0, 0.3)  # unstamped


def test_old_samples_are_dropped_and_a_clock_going_back_restarts():
    h = OdomHistory(window_s=0.1)
    turning(h)  # 0 .. 400 ms
    assert h.at(200 * MS) is None and h.at(350 * MS) is not None
    h.add(1 * MS, (0.0, 0.0, 0.0))  # the simulator restarted
    assert h.at(1 * MS) == (0.0, 0.0, 0.0) and h.at(350 * MS) is None
