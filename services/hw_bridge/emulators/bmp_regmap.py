"""A Bosch barometer's register map behind the smbus2 seam (I2C has no loopback): an object with
``SMBus``'s methods (``read_byte_data``, ``write_byte_data``, ``read_i2c_block_data``,
``write_i2c_block_data``, ``close``) answering for one chip at one address.

It behaves as the datasheets describe: chip id, soft reset (0xB6) back to sleep mode, calibration
registers (the BMP280 datasheet's example values; plausible ones for the BMP388, which documents
none), ctrl_meas / config (or the BMP388's PWR_CTRL / OSR / ODR / CONFIG), measurements only in
normal or forced mode at the output rate the settings give, the IIR filter on the raw values,
and the resolution oversampling gives (BMP280: 16 + osrs - 1 bits, 20 with the filter on). The raw
values are those the datasheet's compensation turns into the simulator's pressure and
temperature (found by bisection: the formulas are monotonic). ``unplug()`` makes every
transaction fail with EREMOTEIO, as a sensor that no longer acknowledges; ``plug()`` is a
power-on: registers back to their reset values.
"""

from __future__ import annotations

import errno
import math
from collections.abc import Callable

from services.hw_bridge.drivers import codec_bmp as bmp

BMP388_EXAMPLE = bmp.Bmp388Calib(
    27030, 19109, -7, 1155, -3195, 35, 1, 25046, 30606, 3, -4, 17215, 16, -60
)
IIR_COEF = {0: 1, 1: 2, 2: 4, 3: 8, 4: 16}
OS_FACTOR = {0: 0, 1: 1, 2: 2, 3: 4, 4: 8, 5: 16, 6: 16, 7: 16}


class BmpRegisterMap:
    def __init__(
        self,
        chip: int = bmp.CHIP_BMP280,
        address: int = 0x76,
        sample: Callable[[], tuple[float, float]] | None = None,
    ) -> None:
        self.chip, self.address = chip, address
        self.sample = sample or (
            lambda: (101325.0, 21.0)
        )  # (pressure [Pa], temperature [degC]) now
        self.plugged = True
        self.measurements = 0
        self._t_s = 0.0
        self.power_on()

    def power_on(self) -> None:
        self.regs = bytearray(256)
        self._next_meas_s = 0.0
        self._filt: tuple[float, float] | None = None
        if self.chip == bmp.CHIP_BMP388:
            self.regs[bmp.REG388_ID] = self.chip
            self.regs[bmp.REG388_CALIB : bmp.REG388_CALIB + 21] = BMP388_EXAMPLE.to_bytes()
            self.regs[bmp.REG388_STATUS] = 0x10  # cmd_rdy
            self.regs[bmp.REG388_DATA : bmp.REG388_DATA + 6] = b"\x00\x00\x80\x00\x00\x80"
        else:
            self.regs[bmp.REG_ID] = self.chip
            self.regs[bmp.REG_CALIB : bmp.REG_CALIB + 24] = bmp.DATASHEET_EXAMPLE.to_bytes()
            self.regs[bmp.REG_DATA : bmp.REG_DATA + 6] = bmp.split20(bmp.SKIPPED) + bmp.split20(
                bmp.SKIPPED
            )

    def plug(self) -> None:
        self.plugged = True
        self.power_on()

    def unplug(self) -> None:
        self.plugged = False

    # -- SMBus -------------------------------------------------------------------------------------
    def _check(self, addr: int) -> None:
        if not self.plugged or addr != self.address:
            raise OSError(errno.EREMOTEIO, "Remote I/O error")

    def read_byte_data(self, addr: int, reg: int) -> int:
        self._check(addr)
        return self.regs[reg]

    def read_i2c_block_data(self, addr: int, reg: int, length: int) -> list[int]:
        self._check(addr)
        return list(self.regs[reg : reg + length])

    def write_byte_data(self, addr: int, reg: int, value: int) -> None:
        self._check(addr)
        if self.chip == bmp.CHIP_BMP388 and reg == bmp.REG388_CMD:
            if value == bmp.RESET_WORD:
                self.power_on()
            return
        if self.chip != bmp.CHIP_BMP388 and reg == bmp.REG_RESET:
            if value == bmp.RESET_WORD:
                self.power_on()
            return
        self.regs[reg] = value & 0xFF
        if reg in (bmp.REG_CTRL_MEAS, bmp.REG388_PWR):
            self._next_meas_s = self._t_s  # a mode change starts a measurement now

    def write_i2c_block_data(self, addr: int, reg: int, data: list[int]) -> None:
        for i, v in enumerate(data):
            self.write_byte_data(addr, reg + i, v)

    def close(self) -> None:
        """A bus handle's close: nothing to release."""

    # -- the simulator's side ---------------------------------------------------------------------
    def step(self, t_s: float) -> None:
        """Run the measurements due by sim time ``t_s``."""
        self._t_s = t_s
        if not self.plugged:
            return
        mode, period_s = self._mode()
        if mode == "sleep":
            return
        if t_s >= self._next_meas_s:
            self._measure()
            if mode == "forced":
                self._clear_forced()
            self._next_meas_s = max(self._next_meas_s + period_s, t_s)

    def _mode(self) -> tuple[str, float]:
        r = self.regs
        if self.chip == bmp.CHIP_BMP388:
            m = (r[bmp.REG388_PWR] >> 4) & 0x3
            period = 1.0 / (200.0 / 2 ** min(r[bmp.REG388_ODR] & 0x1F, 17))
            return ("sleep", "forced", "forced", "normal")[m], period
        m = r[bmp.REG_CTRL_MEAS] & 0x3
        osrs_t, osrs_p = (
            OS_FACTOR[r[bmp.REG_CTRL_MEAS] >> 5],
            OS_FACTOR[(r[bmp.REG_CTRL_MEAS] >> 2) & 0x7],
        )
        sb_ms = [k for k, v in bmp.STANDBY_MS.items() if v == r[bmp.REG_CONFIG] >> 5][0]
        return ("sleep", "forced", "forced", "normal")[m], 1.0 / bmp.output_rate_hz(
            osrs_t, osrs_p, sb_ms
        )

    def _clear_forced(self) -> None:
        if self.chip == bmp.CHIP_BMP388:
            self.regs[bmp.REG388_PWR] &= 0x0F
        else:
            self.regs[bmp.REG_CTRL_MEAS] &= 0xFC

    def _measure(self) -> None:
        p_pa, t_c = self.sample()
        self.measurements += 1
        if self.chip == bmp.CHIP_BMP388:
            adc_t = _solve(
                lambda x: bmp.bmp388_compensate(0, x, BMP388_EXAMPLE)[1], t_c, 0, (1 << 24) - 1
            )
            adc_p = _solve(
                lambda x: bmp.bmp388_compensate(x, adc_t, BMP388_EXAMPLE)[0], p_pa, 0, (1 << 24) - 1
            )
            coef = 1 << ((self.regs[bmp.REG388_CONFIG] >> 1) & 0x7)
            adc_p, adc_t = self._filter(adc_p, adc_t, coef)
            self.regs[bmp.REG388_DATA : bmp.REG388_DATA + 6] = _le24(adc_p) + _le24(adc_t)
            return
        c = bmp.DATASHEET_EXAMPLE
        adc_t = _solve(lambda x: bmp.bmp280_t_fine(x, c) / 5120.0, t_c, 0, (1 << 20) - 1)
        tf = int(bmp.bmp280_t_fine(adc_t, c))
        adc_p = _solve(lambda x: bmp.bmp280_pressure(x, tf, c), p_pa, 0, (1 << 20) - 1)
        coef = IIR_COEF.get((self.regs[bmp.REG_CONFIG] >> 2) & 0x7, 16)
        osrs_p = (self.regs[bmp.REG_CTRL_MEAS] >> 2) & 0x7
        osrs_t = self.regs[bmp.REG_CTRL_MEAS] >> 5
        adc_p, adc_t = self._filter(adc_p, adc_t, coef)
        if coef == 1:  # without the filter, oversampling sets the resolution
            adc_p = _bits(adc_p, 15 + min(osrs_p, 5))
            adc_t = _bits(adc_t, 15 + min(osrs_t, 5))
        self.regs[bmp.REG_DATA : bmp.REG_DATA + 6] = bmp.split20(
            adc_p if osrs_p else bmp.SKIPPED
        ) + bmp.split20(adc_t if osrs_t else bmp.SKIPPED)

    def _filter(self, adc_p: int, adc_t: int, coef: int) -> tuple[int, int]:
        if coef <= 1 or self._filt is None:
            self._filt = (float(adc_p), float(adc_t))
        else:
            fp, ft = self._filt
            self._filt = ((fp * (coef - 1) + adc_p) / coef, (ft * (coef - 1) + adc_t) / coef)
        return int(round(self._filt[0])), int(round(self._filt[1]))


def _solve(f: Callable[[int], float], target: float, lo: int, hi: int) -> int:
    """The integer x in [lo, hi] with f(x) nearest ``target`` (f monotonic, either direction)."""
    rising = f(hi) > f(lo)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        v = f(mid)
        if math.isnan(v) or (v < target) == rising:
            lo = mid
        else:
            hi = mid
    return lo if abs(f(lo) - target) <= abs(f(hi) - target) else hi


def _bits(v: int, n: int) -> int:
    """Keep the top ``n`` of 20 bits."""
    return (v >> (20 - n)) << (20 - n)


def _le24(v: int) -> bytes:
    return bytes([v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF])
