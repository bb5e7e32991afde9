"""SCIP 2.0 encoding against the protocol specification's examples and hand-computed lines
(URG Series Communication Protocol Specification SCIP 2.0, "Data encoding", "Check sum", MD/PP)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.drivers import codec_scip as scip


def test_character_encoding_examples_of_the_spec():
    assert scip.encode(1234, 2) == b"CB"  # 1234 = 010011 010010 -> 19 + 0x30, 18 + 0x30
    assert scip.encode(5432, 3) == b"1Dh"  # 5432 = 000001 010100 111000 -> '1' 'D' 'h'
    assert scip.decode(b"CB") == 1234 and scip.decode(b"1Dh") == 5432
    assert scip.encode(0x123456, 4) == b"4SAF"  # a time stamp: 000100 100011 010001 010110
    assert scip.decode_values(b"1DhCB0" * 1 + b"000", 3).tolist() == [5432, scip.decode(b"CB0"), 0]
    with pytest.raises(scip.ScipError):
        scip.encode(1 << 18, 3)


def test_checksums_of_status_and_parameter_lines():
    assert scip.line(b"00") == b"00P\n"  # 0x30 + 0x30 = 0x60 -> & 0x3F = 0x20 -> + 0x30 = 'P'
    assert scip.line(b"99") == b"99b\n"  # 0x72 -> 0x32 -> 'b'
    # "DMIN:23": 0x44+0x4D+0x49+0x4E+0x3A+0x32+0x33 = 0x1C7 -> 0x07 -> '7'
    assert scip.parse_info([b"PP", b"00P", b"DMIN:23;7"]) == {"DMIN": "23"}
    with pytest.raises(scip.ScipError):
        scip.parse_info([b"PP", b"00P", b"DMIN:23;8"])
    with pytest.raises(scip.ScipError):
        scip.checked(b"00Q")


def test_md_command_and_its_echo():
    assert scip.md_command(0, 1080, 1, 0, 0) == b"MD0000108001000\n"
    assert scip.gd_command(44, 725, 1) == b"GD0044072501\n"
    c = scip.parse_scan_command(b"MD0044072502103;tag")
    assert (c.start, c.end, c.cluster, c.interval, c.scans, c.tag, c.beams) == (
        44,
        725,
        2,
        1,
        3,
        b"tag",
        341,
    )
    assert c.echo(scans_left=2) == b"MD0044072502102;tag"


def test_scan_reply_round_trip_over_many_64_byte_lines():
    cmd = scip.ScanCommand(b"MD", 0, 1080, 1)
    mm = np.random.default_rng(0).integers(0, 60000, 1081)
    data = scip.encode_scan_reply(cmd, 0xABCDEF, mm)
    lines, used = scip.split_reply(data + b"MD")
    assert used == len(data)
    assert len(lines) == 3 + math.ceil(1081 * 3 / 64)  # 3243 bytes: 50 full lines and one of 43
    assert all(len(ln) == 65 for ln in lines[3:-1]) and len(lines[-1]) == 43 + 1
    rep = scip.parse_scan_reply(lines)
    assert rep.status == b"99" and rep.timestamp_ms == 0xABCDEF and np.array_equal(rep.values, mm)


def test_damaged_replies_raise_scip_errors():
    cmd = scip.ScanCommand(b"GD", 0, 100, 1)
    data = bytearray(scip.encode_scan_reply(cmd, 5, np.arange(101)))
    data[40] = 0x30 + (data[40] - 0x30 + 1) % 64  # one character off: its line's sum fails
    with pytest.raises(scip.ScipError):
        scip.parse_scan_reply(scip.split_reply(data)[0])
    short = scip.encode_scan_reply(
        scip.ScanCommand(b"GD", 0, 100, 1), 5, np.arange(100)
    )  # 100 values for 101 steps
    with pytest.raises(scip.ScipError):
        scip.parse_scan_reply(scip.split_reply(short)[0])


def test_sensor_params_give_the_scan_geometry():
    p = scip.SensorParams.from_info(
        {
            "MODL": "UTM-30LX",
            "DMIN": "23",
            "DMAX": "60000",
            "ARES": "1440",
            "AMIN": "0",
            "AMAX": "1080",
            "AFRT": "540",
            "SCAN": "2400",
        }
    )
    assert p.angle_rad(0) == pytest.approx(-3 * math.pi / 4) and p.angle_rad(540) == 0.0
    assert p.angle_rad(1080) == pytest.approx(3 * math.pi / 4)


@pytest.mark.parametrize(
    "beams", [1, 64, 101, 1081]
)  # 64 beams: 192 bytes, three full lines and no short one
def test_the_array_parser_agrees_with_the_line_parser(beams):
    cmd = scip.ScanCommand(b"MD", 0, beams - 1, 1)
    mm = np.random.default_rng(beams).integers(0, 1 << 18, beams)
    data = scip.encode_scan_reply(cmd, 77, mm)
    raw = data[:-1]  # the reply up to its last line's LF
    a, b = scip.parse_scan_raw(raw), scip.parse_scan_reply(scip.split_reply(data)[0])
    assert (
        np.array_equal(a.values, mm)
        and np.array_equal(b.values, mm)
        and a.timestamp_ms == b.timestamp_ms == 77
    )
    assert (
        scip.parse_scan_raw(b"MD0000108001000\n00P\n").status == b"00"
    )  # MD accepted: no data yet
    bad = bytearray(raw)
    bad[-5] = 0x30 + (bad[-5] - 0x30 + 1) % 64
    with pytest.raises(scip.ScipError):
        scip.parse_scan_raw(bytes(bad))
