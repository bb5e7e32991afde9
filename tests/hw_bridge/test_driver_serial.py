"""The RPLIDAR and Kobuki drivers against their emulators over real pseudo-terminals (pyserial):
scans in both modes, odometry from encoder ticks, velocity commands and the watchdog, malformed
packets counted, unplug and reconnect."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from services.hw_bridge.drivers.driver_config import KobukiConfig, RplidarConfig
from services.hw_bridge.drivers.kobuki import KobukiBase
from services.hw_bridge.drivers.rplidar import Rplidar
from services.hw_bridge.emulators.kobuki_emu import KobukiEmulator
from services.hw_bridge.emulators.rplidar_emu import RplidarEmulator, ring_room, wall_clock_driver
from shared.clock import WallClock
from tests.hw_bridge.driver_helpers import until


@pytest.fixture
def rplidar(tmp_path):
    emu = RplidarEmulator(tmp_path / "rplidar", ring_room(3.0, 1.5, 0.25))
    emu.plug()
    stop = threading.Event()
    th = threading.Thread(target=wall_clock_driver, args=(emu, stop), daemon=True)
    th.start()
    yield emu
    stop.set()
    th.join()
    emu.close()


@pytest.mark.parametrize("mode,beams", [("standard", 400), ("express", 800)])
def test_rplidar_scans_the_room(rplidar, mode, beams):
    d = Rplidar(RplidarConfig(port=str(rplidar.path), mode=mode), WallClock(), "r1")
    d.start()
    got = []
    try:
        assert until(
            lambda: len(got) >= 5, lambda t: got.append(m) if (m := d.read(0)) is not None else None
        )
    finally:
        d.close()
    s = got[-1]
    assert (
        len(s.ranges) == beams and s.angle_min == -math.pi and s.range_max == 16.0
    )  # an A2, from GET_INFO
    a = s.angles()
    ahead = np.abs(a) < 0.1
    assert np.allclose(s.ranges[ahead], 1.5 / np.cos(a[ahead]), atol=0.01)  # the wall segment ahead
    far = np.abs(a) > 0.5
    side = far & np.isfinite(s.ranges)
    assert (
        np.allclose(s.ranges[side], 3.0, atol=0.01) and side.sum() >= 0.98 * far.sum()
    )  # every bin filled
    assert "A2" in d.health().info


def test_rplidar_damaged_packets_and_unplug(rplidar):
    d = Rplidar(RplidarConfig(port=str(rplidar.path), mode="express"), WallClock(), "r1")
    d.start()
    try:
        assert until(lambda: d.health().readings >= 3, lambda t: d.read(0))
        rplidar.corrupt(2)
        n = d.health().readings
        assert until(lambda: d.health().readings >= n + 3, lambda t: d.read(0))
        assert d.health().malformed == 2 and d.health().connects == 1
        rplidar.unplug()
        assert until(lambda: d.health().state == "disconnected", timeout_s=2.0)
        rplidar.plug()
        assert until(
            lambda: d.health().state == "connected" and d.health().connects == 2, timeout_s=5.0
        )
    finally:
        d.close()


class _Robot:
    """The Kobuki emulator's world: a unicycle driven by its commands."""

    def __init__(self):
        self.v = self.w = self.x = self.yaw = 0.0
        self.t = None

    def set_velocity(self, v, w):
        self.v, self.w = v, w

    def feed(self, emu):
        def step(t):
            if self.t is not None:
                self.x += self.v * math.cos(self.yaw) * (t - self.t)
                self.yaw += self.w * (t - self.t)
            self.t = t
            emu.step(t, self.v, self.w, self.yaw)

        return step


def test_kobuki_odometry_commands_watchdog_and_reconnect(tmp_path):
    robot = _Robot()
    emu = KobukiEmulator(tmp_path / "kobuki", robot.set_velocity)
    emu.plug()
    d = KobukiBase(KobukiConfig(port=str(emu.path), cmd_timeout_s=0.3), WallClock(), "r1")
    d.start()
    feed = robot.feed(emu)
    try:
        assert until(lambda: d.health().state == "connected", feed)

        def drive(t):
            d.set_velocity(0.4, 0.0)
            feed(t)

        assert until(lambda: robot.x > 0.5, drive)
        assert until(
            lambda: robot.v == 0.0, feed, 2.0
        )  # no set_velocity for 0.3 s: the driver sent zero
        assert d.watchdog_stops == 1
        until(lambda: False, feed, 0.2)
        odo = d.read(0)
        assert odo.pose.x == pytest.approx(robot.x, abs=0.01) and abs(odo.pose.y) < 0.01
        assert until(lambda: d.health().info == "Kobuki fw 1.2.0", feed)  # its reply may come late
        emu.corrupt(2)
        until(lambda: False, feed, 0.2)
        assert d.health().malformed == 2
        emu.unplug()
        assert until(lambda: d.health().state == "disconnected", feed, 2.0)
        emu.plug()
        assert until(
            lambda: d.health().state == "connected" and d.health().connects == 2, feed, 5.0
        )
        until(lambda: False, feed, 0.1)
        assert d.read(0).pose.x == pytest.approx(
            robot.x, abs=0.01
        )  # the pose goes on across the reconnect
    finally:
        d.close()
        emu.close()
