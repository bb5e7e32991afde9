"""AMCL's motion and sensor models against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.nav.core_amcl_models import (
    LikelihoodField,
    motion_std,
    odometry_delta,
    sample_motion_odometry,
    select_beams,
)


def test_odometry_delta_splits_a_step_into_rot1_trans_rot2() -> None:
    rot1, trans, rot2 = odometry_delta((0.0, 0.0, 0.0), (1.0, 1.0, math.pi / 2))
    assert trans == pytest.approx(math.sqrt(2))
    assert rot1 == pytest.approx(math.pi / 4)
    assert rot2 == pytest.approx(math.pi / 4)


def test_odometry_delta_ignores_heading_of_a_tiny_step() -> None:
    rot1, trans, rot2 = odometry_delta((0.0, 0.0, 0.3), (0.005, 0.0, 0.5))
    assert rot1 == 0.0
    assert trans == pytest.approx(0.005)
    assert rot2 == pytest.approx(0.2)


def test_motion_std_hand_computed() -> None:
    # rot1 = pi/4, trans = sqrt 2 with alphas (0.1, 0.2, 0.3, 0.4):
    # s_rot1 = sqrt(0.1 (pi/4)^2 + 0.2 * 2) = 0.679474,
    # s_trans = sqrt(0.3 * 2 + 0.4 (pi/4)^2 * 2) = 1.045696
    s1, st, s2 = motion_std(math.pi / 4, math.sqrt(2), math.pi / 4, (0.1, 0.2, 0.3, 0.4))
    assert s1 == pytest.approx(0.6794741, abs=1e-6)
    assert st == pytest.approx(1.0456960, abs=1e-6)
    assert s2 == pytest.approx(s1)


def test_driving_backwards_is_not_charged_as_a_half_turn() -> None:
    rot1, trans, rot2 = odometry_delta((0.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    assert abs(rot1) == pytest.approx(math.pi)
    s1, st, s2 = motion_std(rot1, trans, rot2, (0.5, 0.1, 0.2, 0.5))
    assert s1 == pytest.approx(math.sqrt(0.1))  # only alpha2 * trans^2: the folded rotation is 0
    assert st == pytest.approx(math.sqrt(0.2))


def test_noise_free_motion_moves_particles_in_their_own_frame() -> None:
    poses = np.array([[1.0, 2.0, math.pi / 2], [0.0, 0.0, 0.0]])
    sample_motion_odometry(
        poses, (5.0, 5.0, 0.0), (6.0, 5.0, 0.0), (0, 0, 0, 0), np.random.default_rng(0)
    )
    np.testing.assert_allclose(poses, [[1.0, 3.0, math.pi / 2], [1.0, 0.0, 0.0]], atol=1e-12)
    # A turn on the spot followed by a step:
    # odom (0,0,0) -> (0, 1, pi/2) is rot1 = pi/2, trans 1, rot2 0.
    p = np.array([[0.0, 0.0, math.pi]])
    sample_motion_odometry(
        p, (0.0, 0.0, 0.0), (0.0, 1.0, math.pi / 2), (0, 0, 0, 0), np.random.default_rng(0)
    )
    np.testing.assert_allclose(p, [[0.0, -1.0, -math.pi / 2]], atol=1e-12)


def test_sampled_translation_spread_matches_alpha3() -> None:
    n = 40000
    poses = np.zeros((n, 3))
    sample_motion_odometry(
        poses, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0, 0, 0.01, 0), np.random.default_rng(1)
    )
    assert poses[:, 0].mean() == pytest.approx(2.0, abs=0.005)
    assert poses[:, 0].std() == pytest.approx(0.2, rel=0.03)  # sqrt(0.01 * 2^2)
    assert np.abs(poses[:, 1]).max() < 1e-12  # no rotation noise with alpha1 = alpha2 = 0


def test_select_beams_takes_evenly_spaced_beams_and_drops_invalid() -> None:
    ranges = np.full(360, 3.0)
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    r, a = select_beams(ranges, angles, 60, 10.0)
    assert len(r) == 60
    expected = np.floor(np.arange(60) * (359 / 59)).astype(int)
    np.testing.assert_allclose(a, angles[expected])
    ranges[expected[:5]] = [np.nan, np.inf, 10.0, 12.0, 0.0]
    r, _ = select_beams(ranges, angles, 60, 10.0)
    assert len(r) == 55
    with pytest.raises(ValueError, match="differ in length"):
        select_beams(np.ones(3), np.ones(4), 60, 10.0)


def _wall_field(unknown: bool = False) -> LikelihoodField:
    """20 x 20 cells of 0.1 m, origin (0, 0); an occupied column at c = 10 (x in [1.0, 1.1))."""
    grid = np.zeros((20, 20), np.int8)
    grid[:, 10] = 100
    if unknown:
        grid[:, 14:] = -1
    return LikelihoodField(grid, 0.1, (0.0, 0.0), max_dist_m=2.0)


def test_distance_transform_of_a_wall() -> None:
    f = _wall_field()
    np.testing.assert_allclose(
        f.distance_at(np.array([[0.55, 0.55], [1.05, 0.3], [0.85, 1.0], [-3.0, 0.0]])),
        [0.5, 0.0, 0.2, 2.0],
        atol=1e-6,
    )


def test_unknown_cells_are_not_obstacles() -> None:
    assert _wall_field(unknown=True).distance_at(np.array([[1.65, 0.5]]))[0] == pytest.approx(
        0.6, abs=1e-6
    )


def test_likelihood_field_weights_hand_computed() -> None:
    f = _wall_field()
    kw = dict(z_hit=0.8, z_rand=0.2, sigma_hit_m=0.2, range_max_m=4.0)
    poses = np.array([[0.55, 0.55, 0.0], [0.35, 0.55, 0.0], [0.55, 0.35, math.pi / 2]])
    # Beam of 0.5 m straight ahead: pose 0 ends in the wall (d = 0): pz = 0.8 + 0.2 / 4 = 0.85.
    w = f.weights(poses[:1], np.array([0.5]), np.array([0.0]), (0.0, 0.0, 0.0), **kw)
    assert w[0] == pytest.approx(1 + 0.85**3)
    # A 0.3 m beam ends at x = 0.85 (d = 0.2 m): pz = 0.8 exp(-0.04 / 0.08) + 0.05.
    w = f.weights(poses[:1], np.array([0.3]), np.array([0.0]), (0.0, 0.0, 0.0), **kw)
    assert w[0] == pytest.approx(1 + (0.8 * math.exp(-0.5) + 0.05) ** 3, rel=1e-6)
    # The laser mount 0.2 m ahead of base: pose 1 sees what pose 0 sees; pose 2 with a beam at
    # -90 deg too.
    w = f.weights(poses, np.array([0.5]), np.array([0.0]), (0.2, 0.0, 0.0), **kw)
    assert w[1] == pytest.approx(1 + 0.85**3)
    w2 = f.weights(poses[2:], np.array([0.5]), np.array([-math.pi / 2]), (0.2, 0.0, 0.0), **kw)
    assert w2[0] == pytest.approx(1 + 0.85**3)
    # An end point off the map scores the max distance (2 m): 0.8 exp(-4 / 0.08) + 0.05 ~ 0.05.
    w = f.weights(poses[:1], np.array([3.0]), np.array([math.pi]), (0.0, 0.0, 0.0), **kw)
    assert w[0] == pytest.approx(1 + 0.05**3, rel=1e-6)
    # Two beams add up.
    w = f.weights(poses[:1], np.array([0.5, 0.3]), np.array([0.0, 0.0]), (0.0, 0.0, 0.0), **kw)
    assert w[0] == pytest.approx(1 + 0.85**3 + (0.8 * math.exp(-0.5) + 0.05) ** 3, rel=1e-6)


def test_bad_maps_are_rejected_with_a_reason() -> None:
    with pytest.raises(ValueError, match="2-D"):
        LikelihoodField(np.zeros(5), 0.05, (0, 0), 2.0)
    with pytest.raises(ValueError, match="resolution"):
        LikelihoodField(np.zeros((5, 5)), 0.0, (0, 0), 2.0)
