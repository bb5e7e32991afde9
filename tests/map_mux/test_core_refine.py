"""ICP refinement on the real GDC maps moved by known rigid transforms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.map_mux.core_align import align_closed, align_ransac
from services.map_mux.core_refine import (
    RefineParams,
    WallModel,
    move_map,
    occupied_points,
    refine_icp,
    refine_maps,
)
from shared.building import FloorMap, load_building
from shared.geometry import SE2, wrap_angle


@pytest.fixture(scope="module")
def floor2():
    from tests.conftest import GDC_BUILDING

    b = load_building(GDC_BUILDING)
    return b, b.load_map("2")


def test_move_map_puts_every_wall_where_the_transform_says(floor2):
    _, fm = floor2
    t = SE2(7.3, -4.1, 0.8)
    mv = move_map(fm, t)
    assert mv.resolution_m == fm.resolution_m
    src = t.apply(occupied_points(fm))
    d, _ = WallModel(occupied_points(mv)).tree.query(src)
    assert np.median(d) < 0.5 * fm.resolution_m and np.percentile(d, 99) < 1.5 * fm.resolution_m
    assert abs(len(occupied_points(mv)) / len(src) - 1) < 0.1
    assert mv.value_at(*t.apply(np.array([-200.0, -200.0]))) == -1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_refine_reaches_a_fraction_of_a_cell_from_rough_features(floor2, seed):
    b, fm = floor2
    rng = np.random.default_rng(seed)
    t_true = SE2(
        float(rng.uniform(-20, 20)),
        float(rng.uniform(-20, 20)),
        float(rng.uniform(-math.pi, math.pi)),
    )
    feats = b.features("2")
    names = sorted(feats)
    fa = np.array([feats[n] for n in names])
    fb = t_true.apply(fa) + rng.normal(0, 0.2, fa.shape)
    seed_t = align_closed(names, fa, fb).transform
    moved = move_map(fm, t_true)
    r = refine_maps(fm, moved, seed_t)
    c = occupied_points(fm).mean(axis=0)
    err_cells = np.linalg.norm(r.transform.apply(c) - t_true.apply(c)) / fm.resolution_m
    err_deg = abs(math.degrees(wrap_angle(r.transform.yaw - t_true.yaw)))
    seed_deg = abs(math.degrees(wrap_angle(seed_t.yaw - t_true.yaw)))
    assert r.accepted and r.inlier_fraction > 0.9
    assert err_cells <= 0.5 and err_deg <= 0.2
    assert err_deg < seed_deg or seed_deg < 0.01


def test_refine_rejects_a_seed_that_puts_walls_nowhere(floor2):
    _, fm = floor2
    moved = move_map(fm, SE2(5.0, 5.0, 0.0))
    far = SE2(300.0, 0.0, 0.0)
    r = refine_maps(fm, moved, far)
    assert not r.accepted and r.transform == far and "overlap" in r.reason


def test_refine_rejects_a_large_jump_and_keeps_the_seed(floor2):
    _, fm = floor2
    moved = move_map(fm, SE2(0.0, 0.0, 0.0))
    seed = SE2(0.6, -0.4, 0.02)
    r = refine_maps(fm, moved, seed, RefineParams(max_shift_m=0.1))
    assert not r.accepted and r.transform == seed and "kept the feature fit" in r.reason


def test_refine_needs_walls():
    empty = FloorMap(np.zeros((50, 50), np.int8), 0.05, (0.0, 0.0, 0.0))
    pts = np.random.default_rng(0).uniform(0, 2, (200, 2))
    r = refine_icp(occupied_points(empty), WallModel(pts), SE2())
    assert not r.accepted and "occupied cells" in r.reason
    with pytest.raises(ValueError, match="wall model needs"):
        WallModel(np.zeros((3, 2)))


def test_refine_real_floors_stays_close_to_the_feature_fit(floor2):
    b, _ = floor2
    names, s, d = b.common_features("3", "2")
    seed = align_ransac(names, s, d, np.random.default_rng(0)).transform
    r = refine_maps(b.load_map("3"), b.load_map("2"), seed)
    assert r.accepted and r.inlier_fraction > 0.3 and r.rms_m < 0.1
    assert math.hypot(r.transform.x - seed.x, r.transform.y - seed.y) < 0.5
    assert abs(math.degrees(r.transform.yaw - seed.yaw)) < 1.0
