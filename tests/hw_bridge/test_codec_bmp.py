"""Bosch barometer compensation against the BMP280 datasheet's worked example (BST-BMP280-DS001
sec. 3.11.3, 3.12: dig_T1 = 27504 ... adc_T = 519888, adc_P = 415148 -> 25.08 degC,
100653.27 Pa)."""

from __future__ import annotations

import pytest

from services.hw_bridge.drivers import codec_bmp as bmp

EX = bmp.DATASHEET_EXAMPLE


def test_double_precision_compensation_of_the_datasheet_example():
    p, t = bmp.bmp280_compensate(415148, 519888, EX)
    assert round(t, 2) == 25.08
    assert p == pytest.approx(100653.27, abs=0.02)


def test_fixed_point_compensation_of_the_datasheet_example():
    tf = bmp.bmp280_t_fine_int(519888, EX)
    assert tf == 128422 and (tf * 5 + 128) >> 8 == 2508  # 25.08 degC in 0.01 degC
    assert bmp.bmp280_pressure_int64(415148, tf, EX) / 256 == pytest.approx(
        100653.27, abs=0.02
    )  # Q24.8


def test_registers_by_hand():
    assert bmp.raw20(0x65, 0x5A, 0xC0) == 415148  # msb << 12 | lsb << 4 | xlsb >> 4
    assert bmp.split20(415148) == bytes([0x65, 0x5A, 0xC0])
    assert EX.to_bytes()[:2] == bytes([0x70, 0x6B])  # dig_T1 = 27504 = 0x6B70, little-endian
    assert bmp.Bmp280Calib.from_bytes(EX.to_bytes()) == EX
    assert bmp.ctrl_meas(2, 16, bmp.MODE_NORMAL) == 0b010_101_11
    assert bmp.config_reg(0.5, 16) == 0b000_100_00
    assert round(bmp.output_rate_hz(2, 16, 0.5), 1) == 26.3  # Table 7, indoor navigation
    with pytest.raises(bmp.BmpError):
        bmp.bmp280_compensate(bmp.SKIPPED, 519888, EX)
    with pytest.raises(bmp.BmpError):
        bmp.Bmp280Calib.from_bytes(bytes(24))


def test_bmp388_scaling_and_odr():
    c = bmp.Bmp388Calib(27030, 19109, -7, 1155, -3195, 35, 1, 25046, 30606, 3, -4, 17215, 16, -60)
    assert bmp.Bmp388Calib.from_bytes(c.to_bytes()) == c and len(c.to_bytes()) == 21
    s = c.scaled()
    assert (
        s[0] == 27030 * 256 and s[3] == pytest.approx((1155 - 16384) / 2**20) and s[7] == 25046 * 8
    )
    _, t = bmp.bmp388_compensate(0, int(27030 * 256 + 1.0 / (19109 / 2**30)), c)
    assert t == pytest.approx(1.0, abs=0.01)  # one degree above par_t1
    assert bmp.bmp388_odr_sel(16, 2) == 3  # 38.3 ms of measurement: 25 Hz (200 / 2^3)
