"""The link between a robot's router and the building's, cut and restored, on loopback
addresses as deploy/fleet.yaml lays them out: the building router on 127.0.0.2, the robot's on
127.0.0.3 linked to it through a relay standing for the robot's Wi-Fi. While the link is down
the robot's own traffic (sensors to its services) goes on through its router; the building's
does not reach it; once restored, the building's reaches it again without any restart."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import pytest

from shared.bus import ZenohBus
from shared.link_relay import LinkRelay
from tests.conftest import REPO, free_port

pytestmark = pytest.mark.system


def start_router(endpoint: str, *connect: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "shared.cli", "router", "--endpoint", endpoint]
    for c in connect:
        cmd += ["--connect", c]
    return subprocess.Popen(
        cmd, cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"}, stderr=subprocess.DEVNULL
    )


class Counter:
    def __init__(self, bus: ZenohBus, key: str) -> None:
        self.n, self.lock = 0, threading.Lock()
        bus.subscribe(key, self._on)

    def _on(self, key: str, payload: bytes) -> None:
        with self.lock:
            self.n += 1

    def count(self) -> int:
        with self.lock:
            return self.n


def flows(pub: ZenohBus, key: str, counter: Counter, within_s: float) -> bool:
    """Whether samples published on ``key`` reach ``counter`` within ``within_s``."""
    before, end = counter.count(), time.monotonic() + within_s
    while time.monotonic() < end:
        pub.publish(key, b"x")
        time.sleep(0.05)
        if counter.count() > before + 2:
            return True
    return False


def test_a_robot_keeps_its_own_traffic_while_its_link_is_cut_and_catches_up_when_it_returns() -> (
    None
):
    port = free_port()
    building_ep, robot_ep = f"tcp/127.0.0.2:{port}", f"tcp/127.0.0.3:{port}"
    relay = LinkRelay(f"127.0.0.3:{port + 1}", f"127.0.0.2:{port}").start()
    building = start_router(building_ep)
    robot = start_router(robot_ep, f"tcp/127.0.0.3:{port + 1}")
    buses: list[ZenohBus] = []
    try:
        b_bus = ZenohBus.connect(building_ep, wait_s=15)
        sensors = ZenohBus.connect(
            robot_ep, wait_s=15
        )  # the robot's devices (the simulator's session)
        nav = ZenohBus.connect(robot_ep, wait_s=15)  # a service on the robot's host
        buses += [b_bus, sensors, nav]
        scans = Counter(nav, "liftnav/r1/sensor/scan")
        claims = Counter(nav, "liftnav/building/b/elevator/A/claim")
        poses = Counter(b_bus, "liftnav/r1/nav/pose")
        assert flows(b_bus, "liftnav/building/b/elevator/A/claim", claims, 20.0), (
            "the link never came up"
        )
        assert flows(nav, "liftnav/r1/nav/pose", poses, 5.0)
        relay.cut()
        time.sleep(1.0)
        assert not flows(b_bus, "liftnav/building/b/elevator/A/claim", claims, 3.0), (
            "the cut link still carried"
        )
        assert flows(sensors, "liftnav/r1/sensor/scan", scans, 3.0), (
            "the robot's own traffic stopped with the link"
        )
        assert nav.router_connected()  # its own router stays its router
        relay.restore()
        t0 = time.monotonic()
        assert flows(b_bus, "liftnav/building/b/elevator/A/claim", claims, 30.0), (
            "the link did not come back"
        )
        back_s = time.monotonic() - t0
        assert flows(nav, "liftnav/r1/nav/pose", poses, 5.0)
        assert back_s < 30.0 and relay.connections >= 2
    finally:
        for bus in buses:
            bus.close()
        relay.stop()
        for p in (robot, building):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
