"""Alignment cores on the real GDC features: closed form exact, PSO as the paper, RANSAC robust."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from services.map_mux.core_align import (
    AlignmentError,
    PsoParams,
    align_closed,
    align_pso,
    align_ransac,
    check_features,
    cost_j,
    cost_j_paper,
    paper_transform,
)
from shared.building import load_building
from shared.geometry import SE2, wrap_angle


@pytest.fixture
def pairs(gdc_building):
    b = load_building(gdc_building)
    return b.common_features("3", "2")


MOVES = [
    SE2(12.0, -7.5, 0.3),
    SE2(-80.0, 40.0, -2.9),
    SE2(3.0, 3.0, math.pi - 1e-3),
    SE2(0.0, 0.0, -math.pi + 1e-3),
]


@pytest.mark.parametrize("t", MOVES)
def test_closed_form_recovers_a_known_transform_exactly(pairs, t):
    names, src, _ = pairs
    r = align_closed(names, src, t.apply(src))
    assert r.transform.x == pytest.approx(t.x, abs=1e-9)
    assert r.transform.y == pytest.approx(t.y, abs=1e-9)
    assert wrap_angle(r.transform.yaw - t.yaw) == pytest.approx(0.0, abs=1e-12)
    assert r.cost_j < 1e-15 and r.rms_m < 1e-8


def test_closed_form_is_the_minimiser_of_j(pairs):
    names, src, dst = pairs
    r = align_closed(names, src, dst)
    assert r.cost_j == pytest.approx(
        0.37911, abs=1e-4
    )  # real SLAM maps: the hand-labelled corners disagree
    rng = np.random.default_rng(3)
    for _ in range(200):  # no nearby transform does better
        d = SE2(*(r.transform.as_tuple() + rng.normal(0, [0.01, 0.01, 0.001])))
        assert cost_j(d, src, dst) >= r.cost_j
    nm = minimize(
        lambda p: cost_j(SE2(*p), src, dst),
        [5.0, -5.0, 1.0],
        method="Nelder-Mead",
        options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000},
    )
    assert r.cost_j <= nm.fun + 1e-12
    assert list(r.residuals_by_name()) == names


def test_paper_parametrisation_rotates_by_minus_alpha(pairs):
    _, src, dst = pairs
    rng = np.random.default_rng(0)
    params = np.column_stack(
        [rng.uniform(-math.pi, math.pi, 20), rng.uniform(-50, 50, 20), rng.uniform(-50, 50, 20)]
    )
    jp = cost_j_paper(params, src, dst)
    for p, j in zip(params, jp, strict=True):
        assert cost_j(paper_transform(*p), src, dst) == pytest.approx(j, rel=1e-12)
    # eq. (6) with alpha: x_hat = cos a x + sin a y + dx  ->  our yaw is -alpha
    assert paper_transform(0.4, 1.0, 2.0).apply(np.array([1.0, 0.0])) == pytest.approx(
        [1.0 + math.cos(0.4), 2.0 - math.sin(0.4)]
    )


@pytest.mark.parametrize("t", [SE2(), *MOVES])
def test_pso_reaches_one_percent_of_the_optimum(pairs, t):
    names, src, dst = pairs
    d = t.apply(dst)
    j_opt = align_closed(names, src, d).cost_j
    r = align_pso(names, src, d, np.random.default_rng(7), PsoParams(translation_bound_m=186.0))
    assert r.cost_j / j_opt - 1 <= 0.01
    assert r.trace[0] > 100 * j_opt  # it started far away ...
    assert np.all(np.diff(r.trace) <= 0)  # ... and the best J never got worse
    assert len(r.trace) == r.iterations + 1 and r.iterations <= 400
    assert (
        r.detail["alpha_rad"] == pytest.approx(-r.transform.yaw, abs=1e-9)
        or abs(abs(r.detail["alpha_rad"]) - math.pi) < 1e-6
    )


def test_pso_keeps_to_its_bounds_and_is_replayable(pairs):
    names, src, dst = pairs
    p = PsoParams(
        translation_bound_m=0.02, alpha_min_rad=-0.005, alpha_max_rad=0.005, max_iterations=100
    )
    r = align_pso(names, src, dst, np.random.default_rng(1), p)
    assert (
        abs(r.transform.x) <= 0.02
        and abs(r.transform.y) <= 0.02
        and abs(r.transform.yaw) <= 0.005 + 1e-12
    )
    # the unconstrained optimum lies outside these bounds, so J is worse than optimal
    assert r.cost_j > align_closed(names, src, dst).cost_j
    r2 = align_pso(names, src, dst, np.random.default_rng(1), p)
    assert r2.transform == r.transform and np.array_equal(r2.trace, r.trace)


def _twelve_features(pairs):
    names, src, _ = pairs
    extra = np.array(
        [[-40.0, -10.0], [25.0, -15.0], [20.0, 30.0], [-30.0, 30.0], [0.0, 10.0], [-15.0, -20.0]]
    )
    return names + [f"wall{i}" for i in range(6)], np.vstack([src, extra])


@pytest.mark.parametrize("k", range(0, 12, 3))
def test_ransac_flags_one_mislabelled_feature(pairs, k):
    names, pts = _twelve_features(pairs)
    rng = np.random.default_rng(k)
    t = SE2(30.0, -12.0, 2.2)
    dst = t.apply(pts) + rng.normal(0, 0.1, pts.shape)
    dst[k] += [4.0, -3.0]
    closed = align_closed(names, pts, dst)
    r = align_ransac(names, pts, dst, rng)
    assert r.outliers() == [names[k]]
    c = pts.mean(axis=0)
    assert np.linalg.norm(r.transform.apply(c) - t.apply(c)) < 0.1
    assert (
        np.linalg.norm(closed.transform.apply(c) - t.apply(c)) > 0.2
    )  # plain least squares is spoiled
    assert r.rms_m < 0.25 and r.residuals_m[k] > 3.0


def test_ransac_with_two_features_is_the_closed_form(pairs):
    names, src, dst = pairs
    r = align_ransac(names[:2], src[:2], dst[:2], np.random.default_rng(0))
    assert r.transform == align_closed(names[:2], src[:2], dst[:2]).transform
    assert "fewer than 3" in r.detail["note"]


def test_too_few_features_name_both_floors():
    with pytest.raises(AlignmentError, match=r"floors '4' and '2' share 1 feature.*need >= 2"):
        check_features(["pipe"], np.zeros((1, 2)), np.zeros((1, 2)), "4", "2")
    with pytest.raises(AlignmentError, match="one point"):
        check_features(["a", "b"], np.zeros((2, 2)), np.ones((2, 2)), "4", "2")
