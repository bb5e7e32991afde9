"""The barometer driver against the register map at the smbus2 seam (BMP280, BME280, BMP388), and
the RealSense driver against the pyrealsense2 stand-in: readings, settings written to the chip,
wrong chips refused, unplug and reconnect; pyrealsense2 itself is never imported."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from services.hw_bridge.drivers import codec_bmp as bmp
from services.hw_bridge.drivers.bmp import BmpBarometer
from services.hw_bridge.drivers.driver_config import BmpConfig, RealSenseConfig
from services.hw_bridge.drivers.realsense import RealSenseCamera
from services.hw_bridge.emulators.bmp_regmap import BmpRegisterMap
from services.hw_bridge.emulators.realsense_standin import RealSenseStandIn
from shared.clock import WallClock
from tests.hw_bridge.driver_helpers import until


def _run(reg, d, pressure_of_t, seconds=4.0, dt=0.02):
    out = []
    state = {"p": pressure_of_t(0.0)}
    reg.sample = lambda: (state["p"], 21.3)
    for i in range(int(seconds / dt)):
        t = i * dt
        state["p"] = pressure_of_t(t)
        reg.step(t)
        m = d.read(int(t * 1e9))
        if m is not None:
            out.append((t, m))
    return out


@pytest.mark.parametrize(
    "driver,chip",
    [("bmp280", bmp.CHIP_BMP280), ("bme280", bmp.CHIP_BME280), ("bmp388", bmp.CHIP_BMP388)],
)
def test_pressure_and_temperature_through_the_registers(driver, chip):
    reg = BmpRegisterMap(chip, 0x77)
    d = BmpBarometer(
        BmpConfig(driver=driver, address=0x77, iir=1), "r1", smbus_factory=lambda bus: reg
    )
    out = _run(reg, d, lambda t: 101325.0 if t < 2.0 else 101277.0)  # one floor up at t = 2 s
    assert len(out) >= 150
    before = [m.pressure_pa for t, m in out if 1.0 < t < 1.95]
    after = [m.pressure_pa for t, m in out if t > 2.1]
    assert np.allclose(before, 101325.0, atol=0.3) and np.allclose(after, 101277.0, atol=0.3)
    assert (
        out[-1][1].temperature_c == pytest.approx(21.3, abs=0.02)
        and out[-1][1].variance_pa2 == 16.0
    )
    assert d.health().state == "connected" and bmp.CHIP_NAMES[chip] in d.health().info


def test_the_settings_reach_the_chip_and_the_iir_filter_smooths_a_step():
    reg = BmpRegisterMap(bmp.CHIP_BMP280, 0x76)
    d = BmpBarometer(
        BmpConfig(osrs_p=16, osrs_t=2, iir=16, standby_ms=0.5), "r1", smbus_factory=lambda bus: reg
    )
    out = _run(reg, d, lambda t: 101325.0 if t < 2.0 else 101277.0)
    assert (
        reg.regs[bmp.REG_CTRL_MEAS] == bmp.ctrl_meas(2, 16, bmp.MODE_NORMAL)
        and reg.regs[bmp.REG_CONFIG] == 0x10
    )
    assert 100 <= reg.measurements <= 110  # 26.3 Hz for 4 s
    # the datasheet's step response of coefficient 16: 22 samples to 75 % (at 26.3 Hz: 0.84 s)
    t75 = next(t for t, m in out if t > 2.0 and m.pressure_pa <= 101325.0 - 0.75 * 48.0)
    assert 0.75 < t75 - 2.0 < 0.95


def test_wrong_chip_unplug_and_reconnect():
    reg = BmpRegisterMap(bmp.CHIP_BMP280, 0x76)
    wrong = BmpBarometer(BmpConfig(driver="bmp388"), "r1", smbus_factory=lambda bus: reg)
    assert wrong.read(0) is None and "not a BMP388" in wrong.health().last_error
    d = BmpBarometer(BmpConfig(backoff_s=0.05), "r1", smbus_factory=lambda bus: reg)
    assert len(_run(reg, d, lambda t: 101000.0, 0.5)) > 0
    reg.unplug()
    assert (
        d.read(0) is None
        and d.health().state == "disconnected"
        and "Remote I/O" in d.health().last_error
    )
    reg.plug()  # powered up again: sleep mode, the driver configures it anew
    assert until(lambda: d.read(0) is not None, lambda t: reg.step(t), 2.0)
    assert d.health().connects == 2 and reg.regs[bmp.REG_CTRL_MEAS] & 0x3 == bmp.MODE_NORMAL


def _image():
    rgb = np.zeros((24, 32, 3), np.uint8)
    rgb[..., 0] = 200  # red
    depth = np.full((24, 32), 1500, np.uint16)
    depth[0, 0] = 0
    return rgb, depth, (30.0, 31.0, 16.0, 12.0)


def test_realsense_frames_through_the_stand_in_and_reconnect():
    cam = RealSenseStandIn(clock_offset_ms=5e6)
    d = RealSenseCamera(
        RealSenseConfig(width=32, height=24, fps=10, timeout_s=0.5),
        WallClock(),
        "r1",
        rs=cam.module,
    )
    d.start()
    rgb, depth, intr = _image()
    feed = lambda t: cam.feed(rgb, depth, intr, t)  # noqa: E731
    got = []
    try:
        assert until(
            lambda: len(got) >= 3,
            lambda t: (feed(t), got.append(m) if (m := d.read(0)) is not None else None),
            5.0,
            0.05,
        )
        f = got[-1]
        assert (f.width, f.height, f.fx, f.fy, f.cx, f.cy) == (32, 24, 30.0, 31.0, 16.0, 12.0)
        assert f.depth_mm[0, 0] == 0 and f.depth_mm[5, 5] == 1500 and f.rgb_jpeg[:2] == b"\xff\xd8"
        assert set(cam.streams) == {cam.module.stream.depth, cam.module.stream.color}
        cam.unplug()
        assert until(lambda: d.health().state == "disconnected", timeout_s=2.0)
        cam.plug()
        assert until(
            lambda: d.health().state == "connected" and d.health().connects == 2, feed, 5.0, 0.05
        )
    finally:
        d.close()
    assert "pyrealsense2" not in sys.modules
