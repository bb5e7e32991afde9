"""RPLIDAR packets against the protocol document (LR001) and hand-computed bytes."""

from __future__ import annotations

import numpy as np
import pytest

from services.hw_bridge.drivers import codec_rplidar as rp


def test_request_checksum_of_the_documents_express_scan_example():
    assert rp.request(rp.CMD_EXPRESS_SCAN, bytes(5)) == bytes.fromhex(
        "a5 82 05 00 00 00 00 00 22"
    )  # A5^82^05 = 22
    assert rp.request(rp.CMD_SCAN) == b"\xa5\x20" and rp.request(rp.CMD_GET_HEALTH) == b"\xa5\x52"
    assert rp.parse_request(b"\x00" + rp.request(rp.CMD_EXPRESS_SCAN, bytes(5))) == (
        rp.CMD_EXPRESS_SCAN,
        bytes(5),
        10,
    )
    with pytest.raises(rp.RplidarError):
        rp.parse_request(bytes.fromhex("a5 82 05 00 00 00 00 00 23"))


def test_response_descriptors():
    assert rp.descriptor(5, rp.MODE_MULTIPLE, rp.TYPE_SCAN) == bytes.fromhex("a5 5a 05 00 00 40 81")
    assert rp.descriptor(20, rp.MODE_SINGLE, rp.TYPE_INFO) == bytes.fromhex("a5 5a 14 00 00 00 04")
    assert rp.descriptor(3, rp.MODE_SINGLE, rp.TYPE_HEALTH) == bytes.fromhex("a5 5a 03 00 00 00 06")
    assert rp.parse_descriptor(bytes.fromhex("a5 5a 54 00 00 40 82")) == (
        84,
        rp.MODE_MULTIPLE,
        rp.TYPE_EXPRESS,
    )


def test_scan_node_by_hand():
    # quality 47, S = 1: 47 << 2 | 0 << 1 | 1 = 0xBD; 90 deg = q6 5760 = 0x1680: (0 << 1 | C) 0x01,
    # 5760 >> 7 = 0x2D; 1000 mm = q2 4000 = 0x0FA0
    node = rp.encode_nodes(np.array([90.0]), np.array([1000.0]), np.array([47]), np.array([True]))
    assert node == bytes.fromhex("bd 01 2d a0 0f")
    a, d, q, s = rp.decode_nodes(node)
    assert (a[0], d[0], q[0], s[0]) == (90.0, 1000.0, 47, True)
    b = np.frombuffer(
        bytes.fromhex("bd 01 2d a0 0f bf 01 2d a0 0f bd 00 2d a0 0f"), np.uint8
    ).reshape(-1, 5)
    assert rp.node_ok(b).tolist() == [True, False, False]  # S == !S, and C missing


def test_capsule_checksum_and_angles_by_hand():
    zeros = np.zeros(32)
    assert rp.encode_capsule(0.0, zeros, zeros)[:2] == b"\xa0\x50"  # XOR of 82 zero bytes
    assert (
        rp.encode_capsule(1.0, zeros, zeros)[:2] == b"\xa0\x54"
    )  # start q6 64 = 0x0040: XOR 0x40 -> nibbles 0, 4
    d = np.arange(32) * 100.0
    t = np.zeros(32)
    t[0] = 8  # 1.0 deg behind the mirror
    cur, nxt = (
        rp.parse_capsule(rp.encode_capsule(10.0, d, t)),
        rp.parse_capsule(rp.encode_capsule(14.0, zeros, zeros)),
    )
    assert np.array_equal(cur.dist_mm, d) and cur.dtheta_deg[0] == 1.0
    ang = rp.capsule_angles(cur, nxt)  # 10 + 4 / 32 k - dtheta (q6 angles: 640 and 896)
    assert (
        ang[0] == pytest.approx(9.0)
        and ang[5] == pytest.approx(10.625)
        and ang[31] == pytest.approx(13.875)
    )
    wrap = rp.capsule_angles(
        rp.parse_capsule(rp.encode_capsule(358.0, zeros, zeros)),
        rp.parse_capsule(rp.encode_capsule(2.0, zeros, zeros)),
    )
    assert wrap[16] == pytest.approx(0.0) and wrap[31] == pytest.approx(
        1.875
    )  # AngleDiff across 360
    bad = bytearray(rp.encode_capsule(10.0, d, t))
    bad[30] ^= 0xFF
    with pytest.raises(rp.RplidarError):
        rp.parse_capsule(bytes(bad))


def test_info_health_and_samplerate_payloads():
    info = rp.DeviceInfo(0x28, (1, 29), 7, b"0123456789abcdef")
    assert (
        info.encode()[:4] == bytes([0x28, 29, 1, 7]) and rp.DeviceInfo.decode(info.encode()) == info
    )
    assert info.series == "A2" and info.range_max_m == 16.0
    assert rp.decode_health(rp.encode_health(2, 0x8001)) == (2, 0x8001)
    assert rp.decode_samplerate(bytes.fromhex("fa 00 7d 00")) == (250, 125)
