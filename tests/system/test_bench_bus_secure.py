"""`liftnav bench bus --secure`: the open and the secured bus measured side by side (small
counts: the figures themselves come from the full bench)."""

from __future__ import annotations

import argparse

import pytest

from shared.bench.bus import run

pytestmark = [pytest.mark.system, pytest.mark.slow]


def test_the_secured_bus_is_measured_beside_the_open_one():
    args = argparse.Namespace(
        rtt_n=50, rtt_64k_n=10, tput_n=500, scan_n=200, endpoint=None, secure=True
    )
    out = run(args)
    assert len(out["plain_runs"]) == len(out["secure_runs"]) == 2
    assert all(r["endpoint"].startswith("tls/") for r in out["secure_runs"])
    assert all(r["endpoint"].startswith("tcp/") for r in out["plain_runs"])
    assert out["secure"]["scan_msgs_per_s"] > 0 and out["scan_msgs_per_s"] > 0
    assert out["secure_over_plain"]["rtt_64b_p50"] > 0
    assert "secure_rtt_within_1.3x" in out["targets"]
