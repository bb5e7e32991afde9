"""Device time -> host time (urg_node's synchronisation): wrap, jitter, offset and resets."""

from __future__ import annotations

import numpy as np

from services.hw_bridge.drivers.timefilter import DeviceClock


def test_stamps_keep_the_device_spacing_across_the_24_bit_wrap_and_lose_the_jitter():
    rng = np.random.default_rng(0)
    clk = DeviceClock(wrap_bits=24, tick_s=1e-3)
    t0_ms = (1 << 24) - 500  # the counter wraps half a second in
    host0 = 5_000_000_000
    stamps, truth = [], []
    for i in range(400):  # 40 Hz for 10 s
        dev_ms = (t0_ms + 25 * i) & 0xFFFFFF
        true_ns = host0 + i * 25_000_000
        latency_ns = int(3e6 + rng.uniform(0, 8e6))  # 3..11 ms of transport and scheduling
        stamps.append(clk.map(dev_ms, true_ns + latency_ns))
        truth.append(true_ns)
    d = np.diff(stamps[100:]) / 1e6
    assert np.allclose(d, 25.0, atol=0.2)  # the device's spacing, not the receive jitter (0..8 ms)
    err = (np.array(stamps[200:]) - np.array(truth[200:])) / 1e6
    assert 4.0 < err.mean() < 10.0 and err.std() < 1.0  # offset = the mean latency, steady
    assert clk.resets == 0


def test_a_device_reboot_restarts_the_filter_but_one_late_packet_does_not():
    clk = DeviceClock(wrap_bits=16, tick_s=1e-3)
    for i in range(50):
        clk.map(1000 + 20 * i, 1_000_000_000 + i * 20_000_000)
    late = clk.map(
        1000 + 20 * 50, 1_000_000_000 + 50 * 20_000_000 + 300_000_000
    )  # 300 ms late once
    assert abs(late - (1_000_000_000 + 50 * 20_000_000)) < 5_000_000 and clk.resets == 0
    host = 1_000_000_000 + 51 * 20_000_000
    for i in range(4):  # rebooted: its counter starts again at 0
        s = clk.map(20 * i, host + i * 20_000_000)
    assert clk.resets == 1 and abs(s - (host + 3 * 20_000_000)) < 1_000_000
