"""Kobuki packets and odometry, by hand from the protocol specification."""

from __future__ import annotations

import math

import pytest

from services.hw_bridge.drivers import codec_kobuki as kb


def test_base_control_packet_by_hand():
    # payload 01 04 64 00 00 00; checksum = 06 ^ 01 ^ 04 ^ 64 = 0x67
    assert kb.base_control(100, 0) == bytes.fromhex("aa 55 06 01 04 64 00 00 00 67")
    payload, used, bad = kb.find_packet(b"\x00\x13" + kb.base_control(100, 0))
    assert (payload, used, bad) == (None, 2, False)  # bytes before the header first
    payload, used, bad = kb.find_packet(kb.base_control(100, 0))
    assert kb.sub_payloads(payload) == [(1, bytes.fromhex("64 00 00 00"))] and used == 10
    broken = bytearray(kb.base_control(100, 0))
    broken[-1] ^= 1
    assert kb.find_packet(bytes(broken)) == (None, 2, True)
    assert kb.find_packet(b"\x01\x02\xaa") == (None, 2, False)  # a split header is kept


def test_speed_radius_cases_and_their_inverse():
    assert kb.speed_radius(0.2, 0.0) == (200, 0)  # straight
    assert kb.speed_radius(0.0, 1.0) == (115, 1)  # in place: the wheel speed b/2 * w
    assert kb.speed_radius(0.2, 0.5) == (258, 400)  # radius 400 mm, outer wheel at 515 mm * 0.5
    v, w = kb.body_velocity(258, 400)
    assert v == pytest.approx(0.2, abs=1e-3) and w == pytest.approx(0.5, abs=2e-3)
    assert kb.body_velocity(-115, 1) == (0.0, pytest.approx(-1.0))
    v, w = kb.body_velocity(*kb.speed_radius(0.3, -0.4))
    assert v == pytest.approx(0.3, abs=2e-3) and w == pytest.approx(-0.4, abs=2e-3)


def test_feedback_round_trip_and_odometry_across_the_16_bit_wrap():
    per_m = kb.TICKS_PER_REV / (2 * math.pi * kb.WHEEL_RADIUS_M)  # 11724.4 ticks per metre
    odo = kb.DiffDriveOdometry()
    start = 65000
    d0 = kb.BasicSensorData.decode(kb.BasicSensorData(1000, start, start).encode()[2:])
    assert odo.update(d0) is False
    n = int(round(per_m))
    d1 = kb.BasicSensorData.decode(
        kb.BasicSensorData(2000, (start + n) & 0xFFFF, (start + n) & 0xFFFF).encode()[2:]
    )
    assert odo.update(d1)
    assert (
        odo.x == pytest.approx(1.0, abs=1e-3)
        and odo.y == pytest.approx(0.0)
        and odo.v_mps == pytest.approx(1.0, abs=1e-3)
    )
    turn = int(round(math.pi / 2 * kb.WHEELBASE_M / 2 * per_m))  # a quarter turn in place
    d2 = kb.BasicSensorData(3000, (start + n - turn) & 0xFFFF, (start + n + turn) & 0xFFFF)
    odo.update(d2)
    assert odo.yaw == pytest.approx(math.pi / 2, abs=1e-3) and odo.x == pytest.approx(1.0, abs=1e-3)
    assert kb.decode_inertial(kb.inertial(9000, -100)[2:]) == (
        pytest.approx(math.pi / 2),
        pytest.approx(-math.radians(1)),
    )
