"""Leg detector on synthetic scans ray-cast against leg circles and walls."""

from __future__ import annotations

import math

import numpy as np

from services.hw_bridge.raycast import cast_circles, cast_segments
from services.people_tracker.core_legs import (
    LegParams,
    detect_legs,
    detect_people,
    fit_circle,
    segment_scan,
)

ANGLES = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 1081)  # 270 deg, 0.25 deg steps
LEG_R = 0.06


def scan(people, walls=(), rng=None, noise_m=0.01, pose=(0.0, 0.0)):
    centers, radii = [], []
    for x, y, heading in people:
        for s in (-1, 1):  # legs 0.22 m apart across the heading
            centers.append((x - s * 0.11 * math.sin(heading), y + s * 0.11 * math.cos(heading)))
            radii.append(LEG_R)
    r, _ = cast_circles(
        np.array(centers).reshape(-1, 2), np.array(radii), pose[0], pose[1], ANGLES, 10.0
    )
    if len(walls):
        r = np.minimum(r, cast_segments(np.array(walls, float), pose[0], pose[1], ANGLES, 10.0))
    if rng is not None:
        r = r + rng.normal(0, noise_m, r.shape)
    return r.astype(np.float32)


def match(found, truth, tol_m):
    hits = 0
    for tx, ty in truth:
        if any(math.hypot(p.x - tx, p.y - ty) < tol_m for p in found):
            hits += 1
    return hits


ROOM = [[[-2, 4], [9, 4]], [[-2, -4], [9, -4]], [[9, -4], [9, 4]]]


def test_people_in_a_room_found_walls_not():
    rng = np.random.default_rng(0)
    people = [(2.0, 0.5, 0.0), (4.0, -1.5, 1.0), (6.0, 1.5, 2.0), (3.0, 2.5, 0.3), (7.5, -2.0, 0.0)]
    found = detect_people(scan(people, ROOM, rng), ANGLES, (0.0, 0.0, 0.0), LegParams())
    assert match(found, [(x, y) for x, y, _ in people], 0.2) == 5
    # Nothing on the walls.
    assert all(abs(p.y) < 3.7 and p.x < 8.7 for p in found)
    assert len(found) <= 6


def test_recall_over_random_scenes():
    rng = np.random.default_rng(1)
    total = hit = false = 0
    for _ in range(30):
        people = []
        while len(people) < 4:
            x, y = rng.uniform(1, 8), rng.uniform(-3.3, 3.3)
            if all(math.hypot(x - a, y - b) > 0.8 for a, b, _ in people):
                people.append((x, y, rng.uniform(-math.pi, math.pi)))
        found = detect_people(scan(people, ROOM, rng), ANGLES, (0.0, 0.0, 0.0), LegParams())
        truth = [(x, y) for x, y, _ in people]
        total += len(truth)
        hit += match(found, truth, 0.3)
        false += sum(all(math.hypot(p.x - tx, p.y - ty) > 0.5 for tx, ty in truth) for p in found)
    # Some people are occluded by others; most are seen, few false alarms.
    assert hit / total >= 0.85
    assert false / 30 <= 0.5


def test_straight_wall_and_wide_box_are_not_legs():
    rng = np.random.default_rng(2)
    walls = ROOM + [
        [[3, -0.5], [3, 0.5]],
        [[3, -0.5], [3.6, -0.5]],
        [[3, 0.5], [3.6, 0.5]],
    ]  # a 1 m box
    assert detect_legs(scan([], walls, rng), ANGLES, (0.0, 0.0, 0.0), LegParams()) == []


def test_mount_offset_moves_detections_into_base_frame():
    r = scan([(3.0, 0.0, 0.0)])
    (p,) = detect_people(r, ANGLES, (0.2, 0.1, math.pi / 2), LegParams())
    # Laser frame (3, 0) -> base frame rotated 90 deg and shifted.
    assert math.hypot(p.x - 0.2, p.y - 3.1) < 0.05 and p.n_legs == 2


def test_segmentation_splits_at_jumps_and_missing_returns():
    r = np.full(40, 2.0, np.float32)
    r[10:20] = 3.0  # jump of 1 m
    r[30] = np.inf  # a missing return
    a = np.linspace(-0.2, 0.2, 40)
    segs = segment_scan(r, a, LegParams(min_points=1))
    assert [(s.first, s.last) for s in segs] == [(0, 9), (10, 19), (20, 29), (31, 39)]


def test_circle_fit_recovers_radius():
    t = np.linspace(-1.0, 1.0, 12)
    pts = np.stack([2 + 0.07 * np.cos(t + math.pi), 0.5 + 0.07 * np.sin(t + math.pi)], 1)
    cx, cy, rad, resid = fit_circle(pts)
    assert abs(cx - 2) < 1e-6 and abs(cy - 0.5) < 1e-6 and abs(rad - 0.07) < 1e-6 and resid < 1e-9
