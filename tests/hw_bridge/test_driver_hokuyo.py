"""The Hokuyo SCIP 2.0 driver against the SCIP server emulator over real loopback TCP: geometry
from PP, ranges, the device clock mapped to host time, malformed replies counted, polled GD,
unplug and reconnect."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.drivers.driver_config import HokuyoConfig
from services.hw_bridge.drivers.hokuyo import HokuyoScip
from services.hw_bridge.emulators.scip_server import ScipEmulator
from shared.clock import WallClock
from tests.hw_bridge.driver_helpers import until


@pytest.fixture
def emu():
    e = ScipEmulator(
        1081, 270.0, 40.0, 0.023, 30.0, clock_offset_ms=(1 << 24) - 300
    )  # its clock wraps early on
    e.plug()
    yield e
    e.close()


def _ranges() -> np.ndarray:
    r = np.linspace(0.5, 12.0, 1081)
    r[100] = np.inf  # no echo
    return r


def test_scans_with_the_devices_geometry_and_stamps(emu):
    d = HokuyoScip(HokuyoConfig(host="127.0.0.1", port=emu.port), WallClock(), "r1")
    d.start()
    got = []

    def feed(t):
        emu.feed(_ranges(), t)
        m = d.read(0)
        if m is not None:
            got.append(m)

    try:
        assert until(lambda: len(got) >= 30, feed, 10.0, 0.025)
    finally:
        d.close()
    s = got[-1]
    assert s.angle_min == pytest.approx(-3 * math.pi / 4) and s.angle_increment == pytest.approx(
        math.radians(0.25)
    )
    assert (s.range_min, s.range_max, len(s.ranges)) == (0.023, 30.0, 1081)
    assert (
        s.ranges[0] == pytest.approx(0.5)
        and s.ranges[1080] == pytest.approx(12.0)
        and np.isinf(s.ranges[100])
    )
    stamps = np.array([m.header.stamp_ns for m in got[5:]])
    assert np.all(np.diff(stamps) > 0)  # across the device clock's wrap
    assert d.health().state == "connected" and "UTM-30LX" in d.health().info


def test_malformed_replies_are_counted_not_fatal_and_unplug_reconnects(emu):
    d = HokuyoScip(HokuyoConfig(host="127.0.0.1", port=emu.port, timeout_s=0.3), WallClock(), "r1")
    d.start()

    def feed(t):
        emu.feed(_ranges(), t)
        d.read(0)

    try:
        assert until(lambda: d.health().readings >= 5, feed)
        emu.corrupt(3)
        n = d.health().readings
        assert until(lambda: d.health().readings >= n + 5, feed)
        h = d.health()
        assert h.malformed == 3 and h.state == "connected" and h.connects == 1
        emu.unplug()
        assert until(lambda: d.health().state == "disconnected", feed, 2.0)
        emu.plug()  # the same port again
        assert until(
            lambda: d.health().state == "connected" and d.health().connects == 2, feed, 5.0
        )
        n = d.health().readings
        assert until(lambda: d.health().readings > n, feed)
    finally:
        d.close()


def test_polled_gd_mode(emu):
    emu.feed(_ranges(), 1.0)
    d = HokuyoScip(
        HokuyoConfig(host="127.0.0.1", port=emu.port, mode="polled", rate_hz=20.0, cluster=3),
        WallClock(),
        "r1",
    )
    d.start()
    try:
        got = []
        assert until(
            lambda: len(got) >= 3,
            lambda t: got.append(m) if (m := d.read(0)) is not None else None,
            5.0,
        )
    finally:
        d.close()
    s = got[-1]
    assert len(s.ranges) == 361 and s.angle_increment == pytest.approx(3 * math.radians(0.25))
    assert s.ranges[0] == pytest.approx(0.5)  # the nearest echo of the cluster
