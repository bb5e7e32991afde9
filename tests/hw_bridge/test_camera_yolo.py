"""The camera's people must read as people to an off-the-shelf detector: YOLOv3-tiny with the
official COCO weights (``models/yolov3-tiny``, fetched by ``make setup``)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from services.hw_bridge.camera import CameraModel, CameraScene, HumanFigure, render_rgbd
from services.hw_bridge.camera_figures import random_appearance

MODELS = Path(__file__).resolve().parents[2] / "models" / "yolov3-tiny"
RES = 0.05


def _net():
    cfg, weights = MODELS / "yolov3-tiny.cfg", MODELS / "yolov3-tiny.weights"
    assert cfg.exists() and weights.exists(), "YOLOv3-tiny weights missing: run `make setup`"
    return cv2.dnn.readNetFromDarknet(str(cfg), str(weights))


def _people_boxes(
    net, rgb: np.ndarray, conf: float = 0.3
) -> list[tuple[float, float, float, float]]:
    """Person boxes (x, y, w, h) in pixels; the frame is letterboxed to a square, as YOLO
    expects."""
    h, w = rgb.shape[:2]
    side = max(h, w)
    pad = np.full((side, side, 3), 127, np.uint8)
    top = (side - h) // 2
    pad[top : top + h, :w] = rgb
    net.setInput(cv2.dnn.blobFromImage(pad, 1 / 255.0, (416, 416), swapRB=False, crop=False))
    boxes, scores = [], []
    for out in net.forward(net.getUnconnectedOutLayersNames()):
        for r in out:
            s = float(r[4] * r[5])  # objectness x P(person)
            if s > conf:
                boxes.append(
                    [
                        (r[0] - r[2] / 2) * side,
                        (r[1] - r[3] / 2) * side - top,
                        r[2] * side,
                        r[3] * side,
                    ]
                )
                scores.append(s)
    keep = np.array(cv2.dnn.NMSBoxes(boxes, scores, conf, 0.45)).ravel()
    return [tuple(boxes[i]) for i in keep]


def detection_rate(net, n: int, seed: int, d_range: tuple[float, float]) -> float:
    """Share of single walkers (random distance, heading, gait, clothes) found at their column."""
    b = np.zeros((240, 500), bool)
    b[:3], b[-3:], b[:, :3], b[:, -3:] = True, True, True, True
    for i in range(5):
        b[40:44, 60 + i * 80 : 100 + i * 80] = True  # office partitions along one side
    scene, cam = CameraScene(b, RES, (0.0, 0.0)), CameraModel()
    fx, _, cx, _ = cam.intrinsics()
    rng = np.random.default_rng(seed)
    hits = 0
    for k in range(n):
        d = rng.uniform(*d_range)
        lat = rng.uniform(-0.15, 0.15) * d
        pose = (2.0, 6.0 + rng.uniform(-1.5, 1.5), 0.0)
        p = HumanFigure(
            k,
            pose[0] + d,
            pose[1] + lat,
            rng.uniform(-math.pi, math.pi),
            rng.uniform(1.55, 1.9),
            *random_appearance(rng),
            rng.uniform(0, 2 * math.pi),
        )
        rgb, _ = render_rgbd(scene, pose, [p], None, cam, rng)
        u = cx - fx * lat / d
        hits += any(
            abs(x + w / 2 - u) < w / 2 + 5
            for x, _, w, _ in _people_boxes(net, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        )
    return hits / n


def test_walkers_between_2_and_6_m_are_detected_as_people() -> None:
    net = _net()
    assert detection_rate(net, 30, seed=11, d_range=(2.0, 6.0)) >= 0.7


def test_an_empty_corridor_has_no_people() -> None:
    net = _net()
    b = np.zeros((240, 500), bool)
    b[:3], b[-3:], b[:, :3], b[:, -3:] = True, True, True, True
    rgb, _ = render_rgbd(
        CameraScene(b, RES, (0.0, 0.0)),
        (2.0, 6.0, 0.0),
        [],
        None,
        CameraModel(),
        np.random.default_rng(0),
    )
    assert _people_boxes(net, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)) == []
