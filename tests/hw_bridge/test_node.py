"""BridgeNode over InMemoryBus: stream rates, cmd/vel to the base, the 0.5 s watchdog, bad
payloads."""

from __future__ import annotations

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.node import BridgeNode
from shared import keys
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.codec import decode
from shared.msgs import Odometry, Pressure, Twist
from shared.msgs.base import Header


class FakeBase:
    rate_hz = 50.0

    def __init__(self, clock):
        self.clock, self.cmds = clock, []

    def read(self, now_ns):
        return Odometry(header=Header(now_ns, "odom", "r1"))

    def set_velocity(self, v, w):
        self.cmds.append((v, w))


class FakeBaro:
    rate_hz = 20.0

    def read(self, now_ns):
        return Pressure(header=Header(now_ns, "base", "r1"), pressure_pa=101000.0)


def test_rates_commands_and_watchdog():
    net = InMemoryBus.Network()
    bus, other = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(1_000_000_000)
    base = FakeBase(clock)
    node = BridgeNode(bus, "r1", clock, HwBridgeConfig(), base, barometer=FakeBaro())
    got = {keys.odom("r1"): [], keys.pressure("r1"): []}
    for k in got:
        other.subscribe(k, lambda key, p: got[key].append(p))
    for _ in range(100):  # 1 s at 100 Hz polling
        clock.advance(0.01)
        node.poll(clock.now_ns())
    assert 49 <= len(got[keys.odom("r1")]) <= 51 and 19 <= len(got[keys.pressure("r1")]) <= 21
    stamps = [decode(p, Odometry).header.stamp_ns for p in got[keys.odom("r1")]]
    assert stamps == sorted(stamps)
    other.publish(keys.cmd_vel("r1"), Twist(linear_mps=0.4, angular_rps=0.1))
    assert base.cmds[-1] == (0.4, 0.1)
    clock.advance(0.4)
    node.poll(clock.now_ns())
    assert base.cmds[-1] == (0.4, 0.1)  # still within 0.5 s
    clock.advance(0.2)
    node.poll(clock.now_ns())
    assert base.cmds[-1] == (0.0, 0.0) and node.watchdog_stops == 1
    other.publish(keys.cmd_vel("r1"), b"not msgpack")  # dropped and counted, never reaches the base
    assert base.cmds[-1] == (0.0, 0.0)
    assert node.node.stats.decode_errors[keys.cmd_vel("r1")] == 1


def test_a_command_past_the_base_limits_is_clamped_and_counted():
    net = InMemoryBus.Network()
    bus, other = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(1_000_000_000)
    base = FakeBase(clock)
    cfg = HwBridgeConfig(max_linear_mps=0.8, max_angular_rps=1.0)
    node = BridgeNode(bus, "r1", clock, cfg, base)
    other.publish(keys.cmd_vel("r1"), Twist(linear_mps=5.0, angular_rps=-3.0))
    assert base.cmds[-1] == (0.8, -1.0)
    other.publish(keys.cmd_vel("r1"), Twist(linear_mps=-0.3, angular_rps=0.5))
    assert base.cmds[-1] == (-0.3, 0.5)
    assert node.node.stats.dropped["cmd_clamped"] == 1
