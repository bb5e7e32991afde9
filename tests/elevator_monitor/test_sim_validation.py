"""The bench's two floor validation sets, small: simulated days and the hw_bridge World."""

from __future__ import annotations

import numpy as np

from services.elevator_monitor.bench.floor_days import simulate_day, storey_heights
from services.elevator_monitor.bench.world_runs import run_world
from services.elevator_monitor.config import MonitorConfig


def test_storeys_are_of_their_own_heights():
    h = storey_heights(np.random.default_rng(0))
    steps = np.diff(h)
    assert h[0] == 0.0 and len(h) == 10
    assert 4.5 <= steps[0] <= 6.0 and np.all((steps[1:] >= 3.4) & (steps[1:] <= 4.4))
    assert np.ptp(steps) > 0.3  # not uniform


def test_a_simulated_day_confirms_every_stop_and_never_a_wrong_floor():
    out = simulate_day(np.random.default_rng(11), MonitorConfig(), rides=8)
    assert out["rides"] >= 8
    assert out["wrong"] == 0 and out["restart_guesses"] == 0
    assert out["right"] == out["rides"]
    assert (
        out["confirm_s"] and max(out["confirm_s"]) < 3.0
    )  # decided within 3 s of the door opening


def test_world_rides_on_the_gdc_building(gdc_building):
    out = run_world(gdc_building, MonitorConfig(), seed=2, sim_s=90.0, label="gdc")
    assert out["false_open"] == 0
    assert out["door_right"] >= 0.99 * out["door_scans"] and out["door_scans"] > 500
    assert out["rides"] >= 3
    assert out["wrong"] == 0 and out["right"] == out["rides"]
