"""Bosch barometers (BMP280, BME280, BMP388): registers, calibration and compensation, no bus.

References:
- BMP280 datasheet BST-BMP280-DS001: sec. 3.11.2 "Trimming parameter readout" (dig_T1..dig_P9 at
  0x88..0x9F, little-endian, T1/P1 unsigned), sec. 3.11.3 and appendix 8.1 "Compensation formulas
  in double precision floating point", 8.2 "in 32 bit fixed point" (temperature) and the 64-bit
  pressure formula of sec. 3.11.3, sec. 3.12 the worked example (dig_T1 = 27504 ... adc_T =
  519888, adc_P = 415148 -> 25.08 degC, 100653.27 Pa), sec. 4.3 the register map (id 0xD0 = 0x58,
  reset 0xE0, ctrl_meas 0xF4 = osrs_t << 5 | osrs_p << 2 | mode, config 0xF5 = t_sb << 5 |
  filter << 2, data 0xF7..0xFC as 20-bit msb/lsb/xlsb[7:4]), sec. 3.8.1 measurement time
  (typical 1 + 2 T_os + 2 P_os + 0.5 ms) and Table 7's use cases.
- BME280 datasheet BST-BME280-DS002: the same pressure and temperature registers and formulas
  (chip id 0x60, humidity oversampling in ctrl_hum 0xF2 which takes effect on the next write of
  ctrl_meas); humidity is not read here.
- BMP388 datasheet BST-BMP388-DS001: sec. 3.11 / 9.1 "Calibration coefficient" (21 bytes from
  0x31, NVM_PAR_T1 .. NVM_PAR_P11 scaled by powers of two) and sec. 9.2 / 9.3 the floating point
  compensation; registers 0x00 chip id 0x50, data 0x04..0x09 (24-bit, xlsb first), PWR_CTRL
  0x1B, OSR 0x1C, ODR 0x1D, CONFIG 0x1F, CMD 0x7E.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

CHIP_BMP280, CHIP_BME280, CHIP_BMP388 = 0x58, 0x60, 0x50
CHIP_NAMES = {CHIP_BMP280: "BMP280", CHIP_BME280: "BME280", CHIP_BMP388: "BMP388"}
OVERSAMPLING = {0: 0, 1: 1, 2: 2, 4: 3, 8: 4, 16: 5}  # factor -> BMP280 osrs field
IIR = {1: 0, 2: 1, 4: 2, 8: 3, 16: 4}  # BMP280 filter coefficient -> field (1 = off)
STANDBY_MS = {0.5: 0, 62.5: 1, 125: 2, 250: 3, 500: 4, 1000: 5, 2000: 6, 4000: 7}
SKIPPED = 0x80000  # the data registers' value of a measurement that was skipped


class BmpError(ValueError):
    """A register content that cannot be a reading (skipped measurement, bad calibration)."""


# -- BMP280 / BME280 -------------------------------------------------------------------------------
REG_CALIB, REG_ID, REG_RESET, REG_CTRL_HUM, REG_STATUS, REG_CTRL_MEAS, REG_CONFIG, REG_DATA = (
    0x88,
    0xD0,
    0xE0,
    0xF2,
    0xF3,
    0xF4,
    0xF5,
    0xF7,
)
RESET_WORD = 0xB6
MODE_SLEEP, MODE_FORCED, MODE_NORMAL = 0, 1, 3


@dataclass(frozen=True)
class Bmp280Calib:
    T1: int
    T2: int
    T3: int
    P1: int
    P2: int
    P3: int
    P4: int
    P5: int
    P6: int
    P7: int
    P8: int
    P9: int

    @classmethod
    def from_bytes(cls, b: bytes) -> Bmp280Calib:
        if len(b) != 24:
            raise BmpError(f"BMP280 calibration is 24 bytes, got {len(b)}")
        c = cls(*struct.unpack("<HhhHhhhhhhhh", bytes(b)))
        if c.T1 == 0 or c.P1 == 0:
            raise BmpError("calibration registers read as zero (not a BMP280, or a failed read)")
        return c

    def to_bytes(self) -> bytes:
        return struct.pack(
            "<HhhHhhhhhhhh",
            self.T1,
            self.T2,
            self.T3,
            self.P1,
            self.P2,
            self.P3,
            self.P4,
            self.P5,
            self.P6,
            self.P7,
            self.P8,
            self.P9,
        )


DATASHEET_EXAMPLE = Bmp280Calib(
    27504, 26435, -1000, 36477, -10685, 3024, 2855, 140, -7, 15500, -14600, 6000
)


def bmp280_t_fine(adc_t: int, c: Bmp280Calib) -> float:
    """Appendix 8.1: t_fine (the temperature carried into the pressure formula);
    T = t_fine / 5120."""
    var1 = (adc_t / 16384.0 - c.T1 / 1024.0) * c.T2
    var2 = (adc_t / 131072.0 - c.T1 / 8192.0) ** 2 * c.T3
    return var1 + var2


def bmp280_pressure(adc_p: int, t_fine: float, c: Bmp280Calib) -> float:
    """Appendix 8.1: pressure [Pa] in double precision."""
    var1 = t_fine / 2.0 - 64000.0
    var2 = var1 * var1 * c.P6 / 32768.0
    var2 = var2 + var1 * c.P5 * 2.0
    var2 = var2 / 4.0 + c.P4 * 65536.0
    var1 = (c.P3 * var1 * var1 / 524288.0 + c.P2 * var1) / 524288.0
    var1 = (1.0 + var1 / 32768.0) * c.P1
    if var1 == 0.0:
        raise BmpError("pressure compensation divides by zero (bad calibration)")
    p = 1048576.0 - adc_p
    p = (p - var2 / 4096.0) * 6250.0 / var1
    var1 = c.P9 * p * p / 2147483648.0
    var2 = p * c.P8 / 32768.0
    return p + (var1 + var2 + c.P7) / 16.0


def bmp280_compensate(adc_p: int, adc_t: int, c: Bmp280Calib) -> tuple[float, float]:
    """(pressure [Pa], temperature [degC]) from the raw 20-bit values."""
    if adc_p == SKIPPED or adc_t == SKIPPED:
        raise BmpError("measurement skipped (raw value 0x80000): the sensor is not measuring")
    tf = bmp280_t_fine(adc_t, c)
    return bmp280_pressure(adc_p, int(tf), c), tf / 5120.0  # 8.1 carries t_fine as a 32-bit integer


def _shr(v: int, n: int) -> int:
    return v >> n  # Python's >> is arithmetic, as the datasheet's C on signed integers


def bmp280_t_fine_int(adc_t: int, c: Bmp280Calib) -> int:
    """Sec. 3.11.3, 32-bit fixed point: t_fine; T [0.01 degC] = (t_fine * 5 + 128) >> 8."""
    var1 = _shr((_shr(adc_t, 3) - (c.T1 << 1)) * c.T2, 11)
    d = _shr(adc_t, 4) - c.T1
    var2 = _shr(_shr(d * d, 12) * c.T3, 14)
    return var1 + var2


def bmp280_pressure_int64(adc_p: int, t_fine: int, c: Bmp280Calib) -> int:
    """Sec. 3.11.3, 64-bit fixed point: pressure in Q24.8 [Pa / 256]."""
    var1 = t_fine - 128000
    var2 = var1 * var1 * c.P6
    var2 = var2 + ((var1 * c.P5) << 17)
    var2 = var2 + (c.P4 << 35)
    var1 = _shr(var1 * var1 * c.P3, 8) + ((var1 * c.P2) << 12)
    var1 = _shr(((1 << 47) + var1) * c.P1, 33)
    if var1 == 0:
        raise BmpError("pressure compensation divides by zero (bad calibration)")
    p = 1048576 - adc_p
    p = _div_trunc(((p << 31) - var2) * 3125, var1)
    var1 = _shr(c.P9 * _shr(p, 13) * _shr(p, 13), 25)
    var2 = _shr(c.P8 * p, 19)
    return _shr(p + var1 + var2, 8) + (c.P7 << 4)


def _div_trunc(a: int, b: int) -> int:
    """C's integer division (towards zero)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def raw20(msb: int, lsb: int, xlsb: int) -> int:
    return (msb << 12) | (lsb << 4) | (xlsb >> 4)


def split20(v: int) -> bytes:
    return bytes([(v >> 12) & 0xFF, (v >> 4) & 0xFF, (v & 0xF) << 4])


def ctrl_meas(osrs_t: int, osrs_p: int, mode: int) -> int:
    return (OVERSAMPLING[osrs_t] << 5) | (OVERSAMPLING[osrs_p] << 2) | mode


def config_reg(standby_ms: float, iir: int) -> int:
    return (STANDBY_MS[standby_ms] << 5) | (IIR[iir] << 2)


def measurement_time_ms(osrs_t: int, osrs_p: int) -> float:
    """Sec. 3.8.1, typical: 1 + 2 T_os + 2 P_os + 0.5 ms (the 0.5 ms only with pressure on)."""
    return 1.0 + 2.0 * osrs_t + (2.0 * osrs_p + 0.5 if osrs_p else 0.0)


def output_rate_hz(osrs_t: int, osrs_p: int, standby_ms: float) -> float:
    """Normal mode: one measurement per t_measure + t_standby (Table 7: x16/x2, 0.5 ms ->
    26.3 Hz)."""
    return 1000.0 / (measurement_time_ms(osrs_t, osrs_p) + standby_ms)


# -- BMP388 ----------------------------------------------------------------------------------------
REG388_ID, REG388_STATUS, REG388_DATA, REG388_PWR, REG388_OSR, REG388_ODR, REG388_CONFIG = (
    0x00,
    0x03,
    0x04,
    0x1B,
    0x1C,
    0x1D,
    0x1F,
)
REG388_CALIB, REG388_CMD = 0x31, 0x7E
OSR388 = {1: 0, 2: 1, 4: 2, 8: 3, 16: 4, 32: 5}
IIR388 = {1: 0, 2: 1, 4: 2, 8: 3, 16: 4, 32: 5, 64: 6, 128: 7}  # coefficient + 1 -> field (1 = off)
NVM388 = "<HHbhhbbHHbbhbb"


@dataclass(frozen=True)
class Bmp388Calib:
    """The datasheet's NVM_PAR_* integers; ``scaled()`` gives the floating point PAR_*."""

    T1: int
    T2: int
    T3: int
    P1: int
    P2: int
    P3: int
    P4: int
    P5: int
    P6: int
    P7: int
    P8: int
    P9: int
    P10: int
    P11: int

    @classmethod
    def from_bytes(cls, b: bytes) -> Bmp388Calib:
        if len(b) != 21:
            raise BmpError(f"BMP388 calibration is 21 bytes, got {len(b)}")
        c = cls(*struct.unpack(NVM388, bytes(b)))
        if c.T1 == 0:
            raise BmpError("calibration registers read as zero (not a BMP388, or a failed read)")
        return c

    def to_bytes(self) -> bytes:
        return struct.pack(NVM388, *(getattr(self, f) for f in self.__dataclass_fields__))

    def scaled(self) -> tuple[float, ...]:
        """(t1, t2, t3, p1, ..., p11) as sec. 9.1 scales them."""
        return (
            self.T1 * 2.0**8,
            self.T2 / 2.0**30,
            self.T3 / 2.0**48,
            (self.P1 - 2**14) / 2.0**20,
            (self.P2 - 2**14) / 2.0**29,
            self.P3 / 2.0**32,
            self.P4 / 2.0**37,
            self.P5 * 2.0**3,
            self.P6 / 2.0**6,
            self.P7 / 2.0**8,
            self.P8 / 2.0**15,
            self.P9 / 2.0**48,
            self.P10 / 2.0**48,
            self.P11 / 2.0**65,
        )


def bmp388_compensate(adc_p: int, adc_t: int, c: Bmp388Calib) -> tuple[float, float]:
    """Sec. 9.2 / 9.3: (pressure [Pa], temperature [degC]) from the raw 24-bit values."""
    t1, t2, t3, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11 = c.scaled()
    d1 = adc_t - t1
    t_lin = d1 * t2 + d1 * d1 * t3
    out1 = p5 + p6 * t_lin + p7 * t_lin**2 + p8 * t_lin**3
    out2 = adc_p * (p1 + p2 * t_lin + p3 * t_lin**2 + p4 * t_lin**3)
    out3 = adc_p * adc_p * (p9 + p10 * t_lin) + adc_p**3 * p11
    return out1 + out2 + out3, t_lin


def raw24(xlsb: int, lsb: int, msb: int) -> int:
    return xlsb | (lsb << 8) | (msb << 16)


def bmp388_measurement_us(osr_p: int, osr_t: int) -> float:
    """Sec. 3.9.2: 234 us + (392 + 2020 * osr_p) us + (163 + 2020 * osr_t) us (both enabled)."""
    return 234.0 + 392.0 + 2020.0 * osr_p + 163.0 + 2020.0 * osr_t


def bmp388_odr_sel(osr_p: int, osr_t: int) -> int:
    """The fastest ODR register value (200 Hz / 2^sel) whose period the measurement fits."""
    t_us = bmp388_measurement_us(osr_p, osr_t)
    sel = 0
    while 1e6 / (200.0 / 2**sel) < t_us and sel < 17:
        sel += 1
    return sel
