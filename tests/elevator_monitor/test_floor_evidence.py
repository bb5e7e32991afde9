"""Floor evidence: robust levels, the baseline fit, the transient mixture and the posterior."""

from __future__ import annotations

import numpy as np
import pytest

from services.elevator_monitor.core_floor_evidence import (
    TransientModel,
    _triangular,
    _uniform,
    fit_baseline,
    floor_posterior,
    robust_level,
)


def test_robust_level_ignores_a_short_pulse_inside_the_interval():
    rng = np.random.default_rng(0)
    t = np.arange(60) * 0.1
    p = 1000.0 + rng.normal(0, 2.0, 60)
    p[20:30] += 12.0  # a 1 s HVAC pulse in a 6 s stop
    lv = robust_level(t, p, noise_pa=2.0)
    assert abs(lv.value_pa - 1000.0) < 2.0  # the mean would be off by 2 Pa, a snapshot by 12
    assert abs(float(np.mean(p)) - 1000.0) > abs(lv.value_pa - 1000.0)
    assert 1.2533 * 2.0 / np.sqrt(60) <= lv.sd_pa < 1.0
    assert robust_level(t[:0], p[:0], 2.0) is None


def test_baseline_fit_follows_the_tide_and_rejects_a_long_pulse():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 400.0, 1.0)  # 1 s bins
    b = 101000.0 + 0.02 * t + rng.normal(0, 0.8, t.size)
    b[100:160] += 11.0  # a 60 s pulse
    fit = fit_baseline(t, b, np.full(t.size, 10), noise_pa=3.0, max_slope_pa_s=0.03)
    assert fit is not None
    assert fit.at(399.0) == pytest.approx(101000.0 + 0.02 * 399.0, abs=0.5)
    assert fit.slope_pa_s == pytest.approx(0.02, abs=0.003)
    assert fit_baseline(t[:5], b[:5], np.full(5, 10), 3.0) is None  # too short: no baseline


def test_transient_densities_integrate_to_one_and_have_bounded_support():
    r = np.linspace(-60, 60, 120001)
    s = np.full_like(r, 1.5)
    assert np.trapezoid(_uniform(r, 12.0, s), r) == pytest.approx(1.0, abs=1e-4)
    assert np.trapezoid(_triangular(r, 12.0, s), r) == pytest.approx(1.0, abs=1e-4)
    tiny = np.full(3, 0.01)
    assert _triangular(np.array([0.0, 12.0, 30.0]), 12.0, tiny) == pytest.approx(
        [1 / 24, 1 / 48, 0.0], abs=1e-4
    )


def test_posterior_confirms_the_floor_a_transient_explains_and_refuses_halfway():
    m = TransientModel(transient_pa=12.0)
    floors = {"3": 0.0, "4": -47.0, "5": -94.0}
    # a ride up one storey that ended in a +10 Pa HVAC pulse: dp = -47 + 10
    best = floor_posterior(-37.0, floors, 1.0, 0.0, 1.0, m)
    assert best[0].floor_id == "4" and best[0].posterior > 0.999
    # the pulse that was on at departure (+9 Pa over the baseline) persists at the stop: dp is clean
    best = floor_posterior(-47.5, floors, 1.0, 9.0, 1.0, m)
    assert best[0].floor_id == "4" and best[0].posterior > 0.9999
    # ... or it ended during the ride: dp = -47 - 9, still floor 4 (the baseline explains it)
    best = floor_posterior(-56.0, floors, 1.0, 9.0, 1.0, m)
    assert best[0].floor_id == "4" and best[0].posterior > 0.999
    # half-way between two floors: ambiguous, neither is decisive
    best = floor_posterior(-70.5, floors, 1.0, 0.0, 1.0, m)
    assert {best[0].floor_id, best[1].floor_id} == {"4", "5"} and best[0].posterior < 0.7
    assert sum(c.posterior for c in best) == pytest.approx(1.0)
