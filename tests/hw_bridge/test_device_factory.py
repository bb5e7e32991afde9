"""The devices section of the hw_bridge params, and the simulator with every real driver talking
to its emulator (in-process, InMemoryBus): sensor streams, a device unplugged and back in
Health, its driver reconnecting, never the bridge down."""

from __future__ import annotations

import threading
import time

import pytest

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.core_world import World
from services.hw_bridge.drivers.driver_config import (
    BmpConfig,
    HokuyoConfig,
    SimDeviceConfig,
    parse_devices,
)
from services.hw_bridge.sim_node import SimNode
from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode
from shared.config import ConfigError, load_config
from shared.msgs import DevicePlug, Health, LaserScan, Odometry, Pressure, RGBDFrame
from tests.conftest import REPO


def test_devices_section_parses_and_names_every_problem(tmp_path):
    d = parse_devices(
        {
            "lidar": {"driver": "hokuyo_scip", "host": "192.168.0.10", "port": 10940},
            "barometer": {"driver": "bmp280", "address": 0x77},
        },
        "x.yaml",
    )
    assert d.lidar == HokuyoConfig(host="192.168.0.10", port=10940) and d.barometer == BmpConfig(
        address=0x77
    )
    assert d.base == SimDeviceConfig() and not d.any_emulated
    for bad, words in [
        ({"lidar": {"driver": "sick"}}, "devices.lidar.driver: 'sick' is unknown"),
        ({"sonar": {"driver": "sim"}}, "devices.sonar: is not a device"),
        ({"lidar": {"driver": "hokuyo_scip", "prot": 1}}, "devices.lidar.prot: unknown field"),
        ({"barometer": {"driver": "bmp280", "iir": 3}}, "devices.barometer.iir: 3 is invalid"),
        (
            {"lidar": {"driver": "rplidar", "mode": "turbo"}},
            "devices.lidar.mode: 'turbo' is invalid",
        ),
    ]:
        with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
            parse_devices(bad)
    p = tmp_path / "hw.yaml"
    p.write_text("cmd_timeout_s: 0.5\ndevices:\n  base: {driver: kobuki, port: /dev/kobuki}\n")
    assert load_config(HwBridgeConfig, p, service="hw_bridge").devices.base.port == "/dev/kobuki"
    cfg = load_config(
        HwBridgeConfig, REPO / "deploy" / "params" / "hw_bridge_emulated.yaml", service="hw_bridge"
    )
    assert cfg.devices.any_emulated and not cfg.devices.all_sim
    assert (
        load_config(
            HwBridgeConfig, REPO / "deploy" / "params" / "hw_bridge_robot.yaml", service="hw_bridge"
        ).devices.lidar.port
        == 10940
    )


def _latest(got, key, typ):
    return decode(got[key][-1][1], typ) if got.get(key) else None


@pytest.fixture
def emulated(gdc_building):
    net = InMemoryBus.Network()
    bus, other = InMemoryBus(net), InMemoryBus(net)
    cfg = load_config(
        HwBridgeConfig, REPO / "deploy" / "params" / "hw_bridge_emulated.yaml", service="hw_bridge"
    )
    world = World.from_files(gdc_building, REPO / "deploy" / "sim" / "gdc.yaml", 1, robot="r1")
    node = SimNode(bus, world, "r1", cfg)
    got: dict = {}
    lock = threading.Lock()

    def on(key, payload):
        with lock:
            got.setdefault(key, []).append((time.monotonic(), payload))

    for k in (
        keys.scan("r1"),
        keys.odom("r1"),
        keys.pressure("r1"),
        keys.rgbd("r1"),
        keys.health("hw_bridge", "r1"),
    ):
        other.subscribe(k, on)
    stop = threading.Event()

    def run():  # what shared.service does with the node: activate, then tick every 10 ms
        node.activate()
        while not stop.is_set():
            node.tick()
            stop.wait(0.01)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    yield node, other, got
    stop.set()
    th.join(timeout=10)
    node.close()


def _wait(cond, timeout_s):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return False


def _device_states(got, role, since):
    return [
        decode(p, Health).devices[role].state
        for t, p in got.get(keys.health("hw_bridge", "r1"), [])
        if t >= since and role in decode(p, Health).devices
    ]


def test_the_simulated_robot_through_real_drivers_and_emulators(emulated):
    node, other, got = emulated
    assert _wait(
        lambda: all(
            len(got.get(k, [])) >= 5
            for k in (keys.scan("r1"), keys.odom("r1"), keys.pressure("r1"), keys.rgbd("r1"))
        ),
        60,
    )
    s = _latest(got, keys.scan("r1"), LaserScan)
    assert (
        len(s.ranges) == 1081 and abs(s.angle_min + 2.35619) < 1e-4 and s.range_max == 30.0
    )  # from the emulated PP
    assert (
        abs(
            _latest(got, keys.pressure("r1"), Pressure).pressure_pa
            - node.world.pressure("r1").pressure_pa
        )
        < 30.0
    )
    assert _latest(got, keys.rgbd("r1"), RGBDFrame).width == 320
    assert _latest(got, keys.odom("r1"), Odometry).header.frame == "odom"
    assert _wait(
        lambda: (
            set(decode(got[keys.health("hw_bridge", "r1")][-1][1], Health).devices)
            == {"lidar", "camera", "barometer", "base"}
        ),
        10,
    )
    for role in ("lidar", "barometer", "base", "camera"):
        t0 = time.monotonic()
        other.publish(keys.sim_device_plug("r1"), DevicePlug(device=role, plugged=False))
        assert _wait(
            lambda r=role, t=t0: any(st != "connected" for st in _device_states(got, r, t)), 5
        ), role
        h = decode(got[keys.health("hw_bridge", "r1")][-1][1], Health)
        assert h.status == "degraded" and role in h.detail
        t1 = time.monotonic()
        other.publish(keys.sim_device_plug("r1"), DevicePlug(device=role, plugged=True))
        assert _wait(lambda r=role, t=t1: "connected" in _device_states(got, r, t), 10), role
    h = decode(got[keys.health("hw_bridge", "r1")][-1][1], Health)
    assert all(h.devices[r].connects >= 2 for r in ("lidar", "barometer", "base", "camera"))
