"""YOLOv3-tiny on the simulator's humanoid figures: detection by distance, 3D position by depth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge import camera  # noqa: E402
from services.people_tracker.core_yolo import (
    Box,
    YoloDetector,
    box_depth_m,
    box_to_point,
    letterbox,
    nms,
)
from services.people_tracker.weights import DEFAULT_DIR, check


@pytest.fixture(scope="module")
def detector():
    check(DEFAULT_DIR)  # `make setup` fetches the weights: missing ones fail, never skip
    return YoloDetector(DEFAULT_DIR, 416)


def corridor():
    g = np.zeros((300, 300), bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    return camera.CameraScene(g, 0.05, (-5.0, -7.5))


@pytest.mark.parametrize("distance_m", [2.5, 4.0, 6.0])
def test_detects_simulated_people_and_places_them(detector, distance_m):
    rng = np.random.default_rng(int(distance_m * 10))
    scene, cam = corridor(), camera.CameraModel()
    fx, fy, cx, cy = cam.intrinsics()
    hits, errors = 0, []
    n = 6
    for _ in range(n):
        lateral = rng.uniform(-0.25, 0.25) * distance_m
        person = camera.HumanFigure(
            1,
            distance_m,
            lateral,
            rng.uniform(-3, 3),
            rng.uniform(1.55, 1.9),
            tuple(int(v) for v in rng.integers(0, 255, 3)),
            (40, 40, 90),
            (220, 180, 150),
            rng.uniform(0, 6.3),
        )
        rgb, depth = camera.render_rgbd(scene, (0.0, 0.0, 0.0), [person], None, cam, rng)
        boxes = detector.detect(rgb)
        if not boxes:
            continue
        hits += 1
        b = max(boxes, key=lambda b: b.score)
        p = box_to_point(b, depth, fx, fy, cx, cy, (0.0, 0.0, 0.0), cam.mount_height_m)
        assert p is not None
        errors.append(math.hypot(p.x - distance_m, p.y - lateral))
        assert 0.8 < p.height_m < 2.3  # top of the box back-projected (a torso-only box is lower)
    assert hits >= n - 1
    assert np.median(errors) < 0.15 and max(errors) < 0.35


def test_empty_corridor_has_no_person(detector):
    rgb, _ = camera.render_rgbd(
        corridor(), (0.0, 0.0, 0.3), [], None, camera.CameraModel(), np.random.default_rng(0)
    )
    assert detector.detect(rgb) == []


def test_letterbox_keeps_aspect_and_pads_grey():
    img = np.full((240, 320, 3), 255, np.uint8)
    out, scale, px, py = letterbox(img, 416)
    assert out.shape == (416, 416, 3) and scale == pytest.approx(1.3) and px == 0 and py == 52
    assert out[0, 0, 0] == pytest.approx(0.5) and out[200, 200, 0] == pytest.approx(1.0)


def test_nms_suppresses_overlap_and_contained_boxes():
    boxes = np.array([[0, 0, 10, 20], [1, 1, 11, 21], [2, 2, 8, 10], [30, 0, 40, 20]], float)
    assert nms(boxes, np.array([0.9, 0.8, 0.7, 0.6]), 0.45) == [0, 3]


def test_box_depth_ignores_background_and_holes():
    depth = np.full((100, 100), 6000, np.uint16)  # wall at 6 m
    depth[20:90, 40:60] = 2500  # person at 2.5 m, narrower than the box
    depth[50:55, 45:50] = 0  # holes
    z = box_depth_m(depth, Box(30, 15, 70, 95, 0.9, 0))
    assert z == pytest.approx(2.5, abs=0.01)
    assert box_depth_m(np.zeros((100, 100), np.uint16), Box(30, 15, 70, 95, 0.9, 0)) is None
