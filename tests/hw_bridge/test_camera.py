"""The simulated RGBD camera: geometry of walls and depth, occlusion, the car interior, bad
input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.camera import CameraModel, CameraScene, HumanFigure, render_rgbd

RES = 0.05


def _room(length_m: float = 10.0, width_m: float = 6.0) -> np.ndarray:
    """A closed box room with 0.2 m walls; inside x in (0.2, length-0.2), y in (0.2, width-0.2)."""
    h, w = int(width_m / RES), int(length_m / RES)
    b = np.zeros((h, w), bool)
    b[:4], b[-4:], b[:, :4], b[:, -4:] = True, True, True, True
    return b


def _person(pid: int, x: float, y: float, yaw: float = math.pi) -> HumanFigure:
    return HumanFigure(pid, x, y, yaw, 1.75, (40, 60, 150), (30, 30, 40), (220, 180, 150), 0.5)


def test_intrinsics_follow_the_field_of_view() -> None:
    fx, fy, cx, cy = CameraModel().intrinsics()
    assert fx == pytest.approx(160.0 / math.tan(math.radians(30.0)))
    assert fy == fx and cx == pytest.approx(159.5) and cy == pytest.approx(119.5)
    with pytest.raises(ValueError, match="min_depth_m"):
        CameraModel(min_depth_m=9.0)


def test_wall_depth_is_the_optical_distance_with_small_noise() -> None:
    scene = CameraScene(_room(), RES, (0.0, 0.0))
    cam = CameraModel()
    rgb, depth = render_rgbd(scene, (5.8, 3.0, 0.0), [], None, cam, np.random.default_rng(0))
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert depth.shape == (240, 320) and depth.dtype == np.uint16
    # The east wall's face is at x = 9.8: 4.0 m ahead, the same optical depth in every column.
    wall = depth[100:140, 40:280].astype(float)
    valid = wall[wall > 0]
    assert valid.size > 0.9 * wall.size
    assert np.median(valid) == pytest.approx(4000, abs=15)
    assert 3 < valid.std() < 60  # sigma(4 m) is about 26 mm
    # Floor rows near the bottom see the floor at mount_height * fy / (v - cy).
    fx, fy, cx, cy = cam.intrinsics()
    assert np.median(depth[230, 100:220]) == pytest.approx(1000.0 * fy / (230 - cy), rel=0.02)


def test_depth_is_zero_beyond_max_range_but_colour_is_rendered() -> None:
    scene = CameraScene(_room(length_m=30.0), RES, (0.0, 0.0))
    rgb, depth = render_rgbd(
        scene, (1.0, 3.0, 0.0), [], None, CameraModel(), np.random.default_rng(1)
    )
    assert (depth[115:125, 150:170] == 0).all()  # far wall at 28.8 m
    assert rgb[115:125, 150:170].mean() > 20  # but it is drawn


def test_people_are_drawn_at_their_depth_and_hidden_behind_walls() -> None:
    blocked = _room()
    scene = CameraScene(blocked, RES, (0.0, 0.0))
    cam = CameraModel()
    rng = np.random.default_rng(2)
    _, empty = render_rgbd(scene, (1.0, 3.0, 0.0), [], None, cam, rng)
    rgb, depth = render_rgbd(scene, (1.0, 3.0, 0.0), [_person(1, 4.0, 3.0)], None, cam, rng)
    centre = depth[110:150, 150:170].astype(float)
    assert np.median(centre[centre > 0]) == pytest.approx(3000, abs=150)  # the torso, 3 m ahead
    assert (
        empty[110:150, 150:170] == 0
    ).all()  # without the person: the far wall at 8.8 m, beyond max_depth_m
    # A wall between camera and person hides the person entirely.
    blocked2 = blocked.copy()
    blocked2[:, int(2.5 / RES) : int(2.7 / RES)] = True
    rgb_a, d_a = render_rgbd(
        CameraScene(blocked2, RES, (0.0, 0.0)),
        (1.0, 3.0, 0.0),
        [],
        None,
        cam,
        np.random.default_rng(3),
    )
    rgb_b, d_b = render_rgbd(
        CameraScene(blocked2, RES, (0.0, 0.0)),
        (1.0, 3.0, 0.0),
        [_person(1, 4.0, 3.0)],
        None,
        cam,
        np.random.default_rng(3),
    )
    assert np.array_equal(d_a, d_b) and np.array_equal(rgb_a, rgb_b)


def test_nearer_person_occludes_a_farther_one() -> None:
    scene = CameraScene(_room(), RES, (0.0, 0.0))
    near, far = _person(1, 3.0, 3.0), _person(2, 6.0, 3.0)
    _, depth = render_rgbd(
        scene, (1.0, 3.0, 0.0), [far, near], None, CameraModel(), np.random.default_rng(4)
    )
    centre = depth[110:150, 155:165].astype(float)
    assert np.median(centre[centre > 0]) == pytest.approx(2000, abs=150)


def test_car_interior_and_doors_have_their_own_look() -> None:
    blocked = _room()
    car = np.zeros_like(blocked)
    car[:, int(8.0 / RES) :] = True  # the east end of the room is "the car"
    cam = CameraModel()
    plain = CameraScene(blocked, RES, (0.0, 0.0))
    with_car = CameraScene(blocked, RES, (0.0, 0.0), car_mask=car)
    a, _ = render_rgbd(plain, (5.8, 3.0, 0.0), [], None, cam, np.random.default_rng(5))
    b, _ = render_rgbd(with_car, (5.8, 3.0, 0.0), [], None, cam, np.random.default_rng(5))
    wall_a, wall_b = (
        a[100:140, 120:200].reshape(-1, 3).mean(0),
        b[100:140, 120:200].reshape(-1, 3).mean(0),
    )
    assert (
        wall_b[2] - wall_b[0] > wall_a[2] - wall_a[0] + 15
    )  # steel is bluish-grey, plaster is warm
    door = np.array([[[7.0, 2.0], [7.0, 4.0]]])
    c, dd = render_rgbd(plain, (5.8, 3.0, 0.0), [], door, cam, np.random.default_rng(5))
    assert np.median(dd[110:130, 150:170]) == pytest.approx(1200, abs=20)
    with pytest.raises(ValueError, match="car_mask shape"):
        CameraScene(blocked, RES, (0.0, 0.0), car_mask=np.zeros((3, 3), bool))


def test_render_is_deterministic_for_a_seed() -> None:
    scene = CameraScene(_room(), RES, (0.0, 0.0))
    p = [_person(1, 4.0, 2.5, 0.3), _person(2, 6.0, 3.5, 2.0)]
    a = render_rgbd(scene, (1.0, 3.0, 0.1), p, None, CameraModel(), np.random.default_rng(9))
    b = render_rgbd(
        CameraScene(_room(), RES, (0.0, 0.0)),
        (1.0, 3.0, 0.1),
        p,
        None,
        CameraModel(),
        np.random.default_rng(9),
    )
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
