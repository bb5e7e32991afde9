"""The real-robot bridge (no simulator) with its drivers on emulated devices: scans and odometry
published, cmd/vel reaching the base, the drivers' links in Health, and the params checked."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.drivers import bmp as bmp_driver
from services.hw_bridge.drivers.driver_config import (
    BmpConfig,
    DevicesConfig,
    HokuyoConfig,
    KobukiConfig,
)
from services.hw_bridge.emulators.bmp_regmap import BmpRegisterMap
from services.hw_bridge.emulators.kobuki_emu import KobukiEmulator
from services.hw_bridge.emulators.scip_server import ScipEmulator
from services.hw_bridge.robot_node import RobotBridge
from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode
from shared.config import ConfigError, load_config
from shared.msgs import Health, LaserScan, Twist
from tests.hw_bridge.driver_helpers import until


def test_robot_bridge_on_emulated_devices(tmp_path, monkeypatch):
    lidar = ScipEmulator(1081, 270.0, 40.0, 0.023, 30.0)
    lidar.plug()
    cmds = []
    base = KobukiEmulator(tmp_path / "kobuki", lambda v, w: cmds.append((v, w)))
    base.plug()
    reg = BmpRegisterMap(address=0x76)
    monkeypatch.setattr(bmp_driver, "_smbus2", lambda bus: reg)  # the I2C bus seam
    devices = DevicesConfig(
        lidar=HokuyoConfig(host="127.0.0.1", port=lidar.port),
        barometer=BmpConfig(),
        base=KobukiConfig(port=str(base.path)),
    )
    cfg = dataclasses.replace(HwBridgeConfig(), devices=devices, publish_rgbd=False)
    net = InMemoryBus.Network()
    bus, other = InMemoryBus(net), InMemoryBus(net)
    got: dict = {}
    for k in (
        keys.scan("r1"),
        keys.odom("r1"),
        keys.pressure("r1"),
        keys.health("hw_bridge", "r1"),
    ):
        other.subscribe(k, lambda key, p: got.setdefault(key, []).append(p))
    node = RobotBridge(bus, "r1", cfg)
    node.activate()

    def feed(t):
        lidar.feed(np.full(1081, 4.0), t)
        base.step(t, 0.0, 0.0, 0.0)
        reg.step(t)
        node.step()

    try:
        assert until(
            lambda: all(
                len(got.get(k, [])) >= 5
                for k in (keys.scan("r1"), keys.odom("r1"), keys.pressure("r1"))
            ),
            feed,
            10.0,
            0.02,
        )
        other.publish(keys.cmd_vel("r1"), Twist(linear_mps=0.25, angular_rps=0.0))
        assert until(lambda: cmds and cmds[-1][0] == pytest.approx(0.25), feed, 2.0, 0.02)
        assert decode(got[keys.scan("r1")][-1], LaserScan).ranges[0] == pytest.approx(4.0)
        assert until(
            lambda: (
                set(decode(got[keys.health("hw_bridge", "r1")][-1], Health).devices)
                == {"lidar", "barometer", "base"}
            ),
            feed,
            3.0,
            0.02,
        )
    finally:
        node.close()
        lidar.close()
        base.close()


def test_a_robot_needs_real_drivers(tmp_path):
    p = tmp_path / "hw.yaml"
    p.write_text("devices:\n  lidar: {driver: hokuyo_scip, host: 127.0.0.1, port: 10940}\n")
    cfg = load_config(HwBridgeConfig, p, service="hw_bridge")
    with pytest.raises(ConfigError, match="devices barometer, base are simulated or emulated"):
        RobotBridge(InMemoryBus(), "r1", cfg)
