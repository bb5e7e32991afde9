"""The fleet simulator (fleet_node): N robots in one world, each robot's devices on its own bus
(its own router in a fleet), the truth on the building's; the auto real-time factor; and a
service on sim time keeping its period in sim seconds at RTF 0.5 as at 1.0."""

from __future__ import annotations

import argparse
import math
import threading
import time

import numpy as np
import pytest

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.core_rtf import AutoRtf
from services.hw_bridge.core_world import World
from services.hw_bridge.fleet_node import FleetSimNode, fleet_layout
from shared import keys
from shared.bus import InMemoryBus
from shared.clock import SimClock
from shared.codec import decode
from shared.config import ConfigError
from shared.guard import run_guarded
from shared.msgs import LaserScan, Odometry, RobotTruth, Twist
from shared.node import Node

CFG = HwBridgeConfig(publish_rgbd=False, truth_rate_hz=20.0)


def fleet(tiny_building, rtf: float = 1.0):
    path, sim = tiny_building
    world = World.from_files(path, sim, robot=None)
    world.add_robot("r1", pose=("1", 5.0, 5.0, 0.0))
    world.add_robot("r2", pose=("1", 7.0, 5.0, math.pi))  # 2 m in front of r1, facing it
    nets = {name: InMemoryBus.Network() for name in ("building", "r1", "r2")}
    buses = {name: InMemoryBus(net) for name, net in nets.items()}
    cfg = HwBridgeConfig(publish_rgbd=False, truth_rate_hz=20.0, real_time_factor=rtf)
    node = FleetSimNode(buses["building"], {"r1": buses["r1"], "r2": buses["r2"]}, world, cfg)
    return node, nets


def collect(net, key: str) -> list[str]:
    seen: list[str] = []
    InMemoryBus(net).subscribe(key, lambda k, p: seen.append(k))
    return seen


def test_each_robot_has_its_own_devices_on_its_own_bus_and_sees_the_other(tiny_building) -> None:
    node, nets = fleet(tiny_building)
    node.activate()
    on_r1 = collect(nets["r1"], "liftnav/**")
    on_building = collect(nets["building"], "liftnav/**")
    scans: list[LaserScan] = []
    InMemoryBus(nets["r1"]).subscribe(
        keys.scan("r1"), lambda k, p: scans.append(decode(p, LaserScan, k))
    )
    InMemoryBus(nets["r1"]).publish(keys.cmd_vel("r1"), Twist(linear_mps=0.3))
    for _ in range(100):  # 1 s (the watchdog stops r1 after 0.5 s without a new command)
        node.step_once()
    assert {k for k in on_r1 if "/sensor/" in k} == {
        keys.scan("r1"),
        keys.odom("r1"),
        keys.pressure("r1"),
    }
    assert keys.sim_clock() in on_r1 and not any(k.startswith("liftnav/sim/truth") for k in on_r1)
    assert not any("/sensor/" in k for k in on_building) and keys.truth_robot("r2") in on_building
    # r2's body stands 2 m ahead of r1 (less what r1 drove): its lidar sees it there
    r = scans[-1]
    ahead = np.asarray(r.ranges)[
        np.abs(r.angle_min + np.arange(len(r.ranges)) * r.angle_increment) < 0.05
    ]
    gap = 2.0 - (node.world.robot_state("r1").x - 5.0)
    assert np.nanmin(ahead) == pytest.approx(
        gap - 0.42 * 0.8 - 0.2, abs=0.25
    )  # less its body and the mount
    assert node.world.robot_state("r1").x > 5.1 and node.world.robot_state("r2").x == pytest.approx(
        7.0
    )


def test_the_fleet_flags_name_what_is_wrong() -> None:
    ns = argparse.Namespace(
        robots="r1,r2", robot_endpoints="tcp/127.0.0.3:7450", starts="", endpoint="tcp/x:1"
    )
    with pytest.raises(ConfigError, match="--robot-endpoints: 1 given for 2 robots"):
        fleet_layout(ns)
    ns.robot_endpoints = ""
    assert fleet_layout(ns) == (["r1", "r2"], ["tcp/x:1", "tcp/x:1"], ["", ""])
    ns.robots = "r1,r1"
    with pytest.raises(ConfigError, match="named twice"):
        fleet_layout(ns)


def test_auto_rtf_settles_where_the_sim_takes_its_share_and_drops_when_starved() -> None:
    a = AutoRtf(target=0.5, hi=2.0, busy_share=0.4)
    for _ in range(30):  # the sim's stepping costs 0.8 of a core per unit of RTF
        a.update(busy=0.8 * a.target, achieved=a.target)
    assert a.target == pytest.approx(0.5, rel=0.05)
    a.update(busy=0.2, achieved=0.1)  # the machine gave the sim a fifth of what it asked
    assert a.target == pytest.approx(0.1)
    for _ in range(40):
        a.update(busy=0.01, achieved=a.target)  # an idle machine: up to the ceiling, 25 % a step
    assert a.target == 2.0
    a.update(busy=0.01, achieved=2.0, lagging=2)  # two services overran their ticks: slower
    assert a.target == pytest.approx(1.6)
    low = AutoRtf(target=0.025, busy_share=0.35)
    low.update(
        busy=0.01, achieved=0.02, quantum=0.02
    )  # one physics step short in a 1 s window: no shortfall
    assert low.target > 0.025


class Driver:
    """A service on sim time: drives r1 forward for 20 ticks of 0.1 s, then stops (its period,
    and so how far it drives, is sim time only if the tick loop keeps sim seconds)."""

    def __init__(self, bus: InMemoryBus, clock: SimClock) -> None:
        self.bus, self.node, self.ticks = bus, Node(bus, "driver", "r1", clock), 0
        self.node.stats.set_status("ok")

    def tick(self) -> None:
        self.ticks += 1
        self.bus.publish(keys.cmd_vel("r1"), Twist(linear_mps=0.5 if self.ticks <= 20 else 0.0))


def drive_at(tiny_building, rtf: float) -> tuple[float, float]:
    node, nets = fleet(tiny_building, rtf)
    truth: list[RobotTruth] = []
    InMemoryBus(nets["building"]).subscribe(
        keys.truth_robot("r1"), lambda k, p: truth.append(decode(p, RobotTruth, k))
    )
    odom: list[Odometry] = []
    bus = InMemoryBus(nets["r1"])
    bus.subscribe(keys.odom("r1"), lambda k, p: odom.append(decode(p, Odometry, k)))
    clock = SimClock(bus)
    stop = threading.Event()
    node.activate()
    sim = threading.Thread(
        target=lambda: [
            node.tick() or time.sleep(0.005) for _ in iter(lambda: stop.is_set(), True)
        ],
        daemon=True,
    )
    sim.start()
    assert clock.wait(5.0)
    time.sleep(1.5)  # the simulator has measured the factor it achieves (each Clock carries it)
    driver = Driver(bus, clock)
    t0 = clock.now_ns()
    th = threading.Thread(
        target=run_guarded,
        args=(driver, bus, 0.1, stop, 50, __import__("logging").getLogger("t"), clock),
        daemon=True,
    )
    th.start()
    while (clock.now_ns() - t0) / 1e9 < 3.0:
        time.sleep(0.05)
    stop.set()
    th.join(5)
    sim.join(5)
    return truth[-1].pose.x - 5.0, driver.ticks / ((clock.now_ns() - t0) / 1e9)


def test_a_service_on_sim_time_at_rtf_half_behaves_as_at_one(tiny_building) -> None:
    """The scripted run twice, at RTF 1.0 and 0.5: 20 ticks of 0.1 sim-s at 0.5 m/s drive 1 m in
    both (ticks paced in wall time would drive 0.5 m at RTF 0.5), at 10 ticks per sim second."""
    full_m, full_hz = drive_at(tiny_building, 1.0)
    half_m, half_hz = drive_at(tiny_building, 0.5)
    assert full_m == pytest.approx(1.0, abs=0.15)
    assert half_m == pytest.approx(full_m, abs=0.15)  # a tick's jitter at either end: 0.05 m each
    assert half_hz == pytest.approx(10.0, rel=0.2) and full_hz == pytest.approx(10.0, rel=0.2)
