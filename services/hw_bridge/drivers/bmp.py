"""Bosch BMP280 / BME280 / BMP388 barometers over Linux I2C (smbus2): ``driver: bmp280`` etc.

Connecting: read the chip id (it must match the configured driver), soft-reset, read the
calibration registers, write oversampling, IIR filter and standby / output rate, and start normal
mode (BME280: ctrl_hum first, as its datasheet requires). Reading (at the bridge's rate): one
burst read of the data registers, the datasheet's compensation (``codec_bmp``), a Pressure
stamped with the host time of the read. An I2C error (the sensor unplugged: EREMOTEIO) or a
skipped measurement is recorded in Health and the next read after ``backoff_s`` reconnects and
reconfigures (a sensor that lost power has forgotten its settings). Synchronous: an I2C
transaction takes well under a millisecond, so no thread.

The bus is a seam: ``smbus_factory(bus)`` returns an ``smbus2.SMBus`` on a robot and the
register-map emulator in the simulator.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from services.hw_bridge.drivers import codec_bmp as bmp
from services.hw_bridge.drivers.driver_config import BmpConfig
from services.hw_bridge.drivers.link import DeviceError, LinkStats
from shared.clock import Clock
from shared.msgs import Pressure
from shared.msgs.base import Header

EXPECTED = {"bmp280": bmp.CHIP_BMP280, "bme280": bmp.CHIP_BME280, "bmp388": bmp.CHIP_BMP388}


def _smbus2(bus: int):
    import smbus2

    return smbus2.SMBus(bus)


class BmpBarometer:
    role = "barometer"

    def __init__(
        self,
        cfg: BmpConfig,
        robot: str = "",
        smbus_factory: Callable[[int], Any] | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.cfg, self.robot = cfg, robot
        self.clock = clock
        self.factory = smbus_factory or (
            lambda bus: _smbus2(bus)
        )  # looked up when opening: the seam tests replace
        self.rate_hz = cfg.rate_hz
        self.stats = LinkStats(
            self.role, cfg.driver, f"i2c-{cfg.bus}@{cfg.address:#04x}", self._now_s
        )
        self._bus: Any = None
        self._calib: bmp.Bmp280Calib | bmp.Bmp388Calib | None = None
        self._retry_at = 0.0

    def _now_s(self) -> float:
        """The deployment's clock (sim time under the simulator), as the streaming drivers judge
        silence."""
        return self.clock.now_ns() * 1e-9 if self.clock is not None else time.monotonic()

    # -- the bridge's side ------------------------------------------------------------------------
    def read(self, now_ns: int) -> Pressure | None:
        if self._calib is None:
            if self._now_s() < self._retry_at:
                return None
            if not self._connect():
                return None
        try:
            p_pa, t_c = self._measure()
        except bmp.BmpError:
            return (
                None  # no conversion yet after (re)configuring: Health shows it stale if it lasts
            )
        except OSError as exc:
            self._lost(exc)
            return None
        if (
            not 30000.0 <= p_pa <= 125000.0 or not -40.0 <= t_c <= 85.0
        ):  # the datasheets' operating range
            self.stats.malformed_packet(
                f"reading {p_pa:.0f} Pa, {t_c:.1f} degC outside the sensor's range"
            )
            return None
        self.stats.reading()
        return Pressure(
            header=Header(now_ns, "base", self.robot),
            pressure_pa=p_pa,
            variance_pa2=self.cfg.noise_pa**2,
            temperature_c=t_c,
        )

    def health(self):
        return self.stats.health(max(0.5, 3.0 / self.rate_hz))

    def start(self) -> None:
        self._connect()

    def close(self) -> None:
        if self._bus is not None:
            try:
                self._bus.close()
            except OSError:
                pass
            self._bus = None

    # -- the link ---------------------------------------------------------------------------------
    def _lost(self, exc: BaseException) -> None:
        self.stats.failed(exc)
        self._calib = None
        self._retry_at = self._now_s() + self.cfg.backoff_s
        self.close()

    def _connect(self) -> bool:
        c = self.cfg
        try:
            if self._bus is None:
                self._bus = self.factory(c.bus)
            is388 = c.driver == "bmp388"
            chip = self._bus.read_byte_data(c.address, bmp.REG388_ID if is388 else bmp.REG_ID)
            if chip != EXPECTED[c.driver]:
                raise DeviceError(
                    f"chip id {chip:#04x} at {c.address:#04x} is not a {c.driver.upper()} "
                    f"({bmp.CHIP_NAMES.get(chip, 'unknown')}; fix: set driver to match)"
                )
            self._configure388() if is388 else self._configure280(chip)
        except (OSError, DeviceError, bmp.BmpError) as exc:
            self._lost(exc)
            return False
        self.stats.connected(
            f"{bmp.CHIP_NAMES[chip]} osrs_p x{c.osrs_p} osrs_t x{c.osrs_t} iir {c.iir}"
        )
        return True

    def _configure280(self, chip: int) -> None:
        b, a, c = self._bus, self.cfg.address, self.cfg
        b.write_byte_data(a, bmp.REG_RESET, bmp.RESET_WORD)
        self._wait_nvm(lambda: b.read_byte_data(a, bmp.REG_STATUS) & 0x01)
        calib = bmp.Bmp280Calib.from_bytes(bytes(b.read_i2c_block_data(a, bmp.REG_CALIB, 24)))
        if chip == bmp.CHIP_BME280:
            b.write_byte_data(
                a, bmp.REG_CTRL_HUM, 0x01
            )  # humidity x1 (not read): ctrl_meas below applies it
        b.write_byte_data(a, bmp.REG_CONFIG, bmp.config_reg(c.standby_ms, c.iir))
        b.write_byte_data(a, bmp.REG_CTRL_MEAS, bmp.ctrl_meas(c.osrs_t, c.osrs_p, bmp.MODE_NORMAL))
        self._calib = calib

    def _configure388(self) -> None:
        b, a, c = self._bus, self.cfg.address, self.cfg
        b.write_byte_data(a, bmp.REG388_CMD, bmp.RESET_WORD)
        self._wait_nvm(lambda: not (b.read_byte_data(a, bmp.REG388_STATUS) & 0x10))  # cmd_rdy
        calib = bmp.Bmp388Calib.from_bytes(bytes(b.read_i2c_block_data(a, bmp.REG388_CALIB, 21)))
        b.write_byte_data(a, bmp.REG388_OSR, (bmp.OSR388[c.osrs_t] << 3) | bmp.OSR388[c.osrs_p])
        b.write_byte_data(a, bmp.REG388_CONFIG, bmp.IIR388[c.iir] << 1)
        b.write_byte_data(
            a, bmp.REG388_ODR, bmp.bmp388_odr_sel(c.osrs_p, c.osrs_t)
        )  # an ODR the oversampling fits
        b.write_byte_data(a, bmp.REG388_PWR, 0x33)  # pressure and temperature on, normal mode
        self._calib = calib

    @staticmethod
    def _wait_nvm(busy: Callable[[], int | bool], timeout_s: float = 0.05) -> None:
        end = time.monotonic() + timeout_s
        while busy():
            if time.monotonic() > end:
                raise DeviceError("the sensor stays busy after a reset")
            time.sleep(0.002)

    def _measure(self) -> tuple[float, float]:
        b, a = self._bus, self.cfg.address
        if isinstance(self._calib, bmp.Bmp388Calib):
            d = b.read_i2c_block_data(a, bmp.REG388_DATA, 6)
            adc_p, adc_t = bmp.raw24(d[0], d[1], d[2]), bmp.raw24(d[3], d[4], d[5])
            if adc_p == 0x800000 or adc_t == 0x800000 or adc_p == 0:
                raise bmp.BmpError("measurement not ready (raw 0x800000)")
            return bmp.bmp388_compensate(adc_p, adc_t, self._calib)
        d = b.read_i2c_block_data(a, bmp.REG_DATA, 6)
        return bmp.bmp280_compensate(
            bmp.raw20(d[0], d[1], d[2]), bmp.raw20(d[3], d[4], d[5]), self._calib
        )
