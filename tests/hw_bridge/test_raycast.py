"""Ray casting against analytic walls, segments and circles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.raycast import GridCaster, cast_circles, cast_grid, cast_segments

RES = 0.05


def box_grid(size_m: float = 20.0) -> np.ndarray:
    """A closed square room [0, size]^2 with 10 cm walls on the outside edges, origin (0, 0)."""
    n = int(round(size_m / RES))
    g = np.zeros((n, n), bool)
    g[:2, :] = g[-2:, :] = True
    g[:, :2] = g[:, -2:] = True
    return g


def test_ranges_to_axis_aligned_walls_are_exact():
    g = box_grid()
    # Inner faces of the walls: x = 0.10 and x = 19.90, same for y.
    x, y = 5.0, 7.0
    angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])
    r = cast_grid(g, RES, (0.0, 0.0), x, y, angles, 30.0)
    np.testing.assert_allclose(r, [19.9 - x, 19.9 - y, x - 0.1, y - 0.1], atol=0.005)


def test_ranges_along_oblique_rays_match_geometry():
    g = box_grid()
    x, y = 6.3, 4.1
    angles = np.linspace(-math.pi, math.pi, 721, endpoint=False)
    r = cast_grid(g, RES, (0.0, 0.0), x, y, angles, 40.0)
    # Analytic distance to the inner square [0.1, 19.9]^2 from inside.
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (19.9 - x) / c, np.where(c < 0, (0.1 - x) / c, np.inf))
        ty = np.where(s > 0, (19.9 - y) / s, np.where(s < 0, (0.1 - y) / s, np.inf))
    expect = np.minimum(tx, ty)
    err = np.abs(r - expect)
    assert np.median(err) < 0.005
    assert err.max() < RES * 1.5  # corner cells can be clipped by at most about a cell


def test_max_range_and_open_space_give_inf():
    g = np.zeros((200, 200), bool)
    g[:, 150] = True  # one wall at x in [7.5, 7.55)
    r = cast_grid(g, RES, (0.0, 0.0), 2.0, 5.0, np.array([0.0, math.pi]), 30.0)
    assert r[0] == pytest.approx(5.5, abs=0.005)
    assert math.isinf(r[1])  # leaves the map: nothing seen
    r = cast_grid(g, RES, (0.0, 0.0), 2.0, 5.0, np.array([0.0]), 4.0)
    assert math.isinf(r[0])  # wall beyond max range


def test_origin_offset_and_cache_reuse():
    g = box_grid()
    a = cast_grid(g, RES, (-10.0, -10.0), 0.0, 0.0, np.array([0.0]), 30.0)
    b = GridCaster.build(g, RES, (-10.0, -10.0)).cast(0.0, 0.0, np.array([0.0]), 30.0)
    assert a[0] == pytest.approx(9.9, abs=0.005) and b[0] == pytest.approx(a[0])


def test_inside_an_obstacle_returns_zero_and_bad_grid_raises():
    g = box_grid()
    assert cast_grid(g, RES, (0.0, 0.0), 0.02, 5.0, np.array([0.0]), 30.0)[0] == 0.0
    with pytest.raises(ValueError, match="2-D"):
        GridCaster.build(np.zeros(5, bool), RES, (0.0, 0.0))


def test_segments_exact():
    seg = np.array([[[2.0, -1.0], [2.0, 1.0]], [[5.0, -10.0], [5.0, 10.0]]])
    angles = np.array([0.0, math.atan2(0.5, 2.0), math.atan2(2.0, 2.0), math.pi])
    r = cast_segments(seg, 0.0, 0.0, angles, 30.0)
    assert r[0] == pytest.approx(2.0)
    assert r[1] == pytest.approx(math.hypot(2.0, 0.5))
    assert r[2] == pytest.approx(5.0 * math.sqrt(2.0))  # misses the short one, hits the long one
    assert math.isinf(r[3])
    assert np.all(np.isinf(cast_segments(np.zeros((0, 2, 2)), 0, 0, angles, 30.0)))


def test_circles_nearest_and_index():
    centers = np.array([[3.0, 0.0], [6.0, 0.0], [0.0, 4.0]])
    radii = np.array([0.5, 1.0, 0.1])
    r, hit = cast_circles(centers, radii, 0.0, 0.0, np.array([0.0, math.pi / 2, math.pi]), 30.0)
    assert r[0] == pytest.approx(2.5) and hit[0] == 0
    assert r[1] == pytest.approx(3.9) and hit[1] == 2
    assert math.isinf(r[2]) and hit[2] == -1
    r, hit = cast_circles(centers, radii, 0.0, 0.0, np.array([0.0]), 2.0)
    assert math.isinf(r[0]) and hit[0] == -1
