"""Lidar leg detector after Arras, Martinez Mozos & Burgard (ICRA 2007, "Using boosted features
for the detection of people in 2D range data") and leg_tracker (Leigh et al. 2015).

1. Segmentation: consecutive returns are split where the Euclidean gap exceeds
   ``jump_m`` (widened with range by the beam spacing), or at a missing return.
2. Features per segment (Arras' set): number of points, standard deviation from the centroid,
   mean average deviation from the median, jump distances to the preceding and succeeding
   segments, width, linearity (line-fit residual), circularity (circle-fit residual), radius
   of the fitted circle, boundary length and regularity, mean curvature, mean angular
   difference, and the distance from the sensor.
3. Classification: Arras trains AdaBoost on those features; with no labelled data here, the
   classifier is a product of soft gates on the discriminative features (radius, width,
   circularity vs linearity, standing out from the background), each documented below.
   A wide, round segment is two legs seen as one (legs together).
   A segment whose returns lie on mapped structure (``on_structure``: the static map's walls and
   furniture, the elevator door lines, after the scan-to-map alignment) is structure whatever
   its shape: a desk corner, a door jamb or the edge of a sliding door panel can be as round and
   as small as a leg, but a leg is never drawn in the map.
4. Pairing: legs are paired into people closest pair first (greedy nearest neighbour, as
   leg_tracker's pairing) among pairs closer than ``max_pair_m``; a lone leg (the other
   occluded) is a person with lower confidence.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LegParams:
    jump_m: float = 0.13  # segmentation gap (leg_tracker's cluster_dist_euclid)
    min_points: int = 3
    max_range_m: float = 10.0
    leg_radius_m: tuple[float, float] = (0.025, 0.14)  # plausible fitted leg radius
    leg_width_m: tuple[float, float] = (0.04, 0.30)
    merged_width_m: tuple[float, float] = (0.22, 0.50)  # two legs touching
    min_background_jump_m: float = 0.15  # a leg stands in front of what is behind it
    max_pair_m: float = 0.55  # farthest apart two legs of one person are
    min_leg_score: float = 0.5
    lone_leg_confidence: float = 0.5  # person confidence from a single unpaired leg
    structure_fraction: float = (
        0.6  # a segment with this share of its returns on mapped structure is structure
    )


@dataclass(frozen=True)
class Segment:
    """One cluster of returns: its points (N, 2) in the laser frame and the Arras features."""

    points: np.ndarray
    first: int  # index of the first beam
    last: int
    features: dict[str, float]


@dataclass(frozen=True)
class Leg:
    x: float  # leg centre, base frame [m]
    y: float
    radius_m: float
    score: float
    merged: bool  # both legs in one segment


@dataclass(frozen=True)
class LegPerson:
    """A person from the legs, in the robot base frame [m]."""

    x: float
    y: float
    confidence: float
    n_legs: int


def segment_scan(
    ranges: np.ndarray, angles: np.ndarray, p: LegParams, range_min_m: float = 0.0
) -> list[Segment]:
    """Split a scan into clusters at range jumps and missing returns; compute Arras' features."""
    r = np.asarray(ranges, dtype=np.float64)
    a = np.asarray(angles, dtype=np.float64)
    valid = np.isfinite(r) & (r > max(range_min_m, 1e-3)) & (r <= p.max_range_m)
    r = np.where(valid, r, 0.0)
    xy = np.stack([r * np.cos(a), r * np.sin(a)], 1)
    dtheta = abs(float(a[1] - a[0])) if len(a) > 1 else 0.0
    gap = np.full(len(r), np.inf)
    gap[1:] = np.hypot(*(xy[1:] - xy[:-1]).T)
    thr = np.maximum(p.jump_m, 3.0 * r * dtheta)
    starts = valid & (~np.roll(valid, 1) | (gap > thr))
    starts[0] = valid[0]
    segs: list[tuple[int, int]] = []
    i, n = 0, len(r)
    while i < n:
        if not starts[i]:
            i += 1
            continue
        j = i + 1
        while j < n and valid[j] and not starts[j]:
            j += 1
        segs.append((i, j - 1))
        i = j
    out = []
    for s, e in segs:
        if e - s + 1 < p.min_points:
            continue
        prev_r = r[s - 1] if s > 0 and valid[s - 1] else math.inf
        next_r = r[e + 1] if e + 1 < n and valid[e + 1] else math.inf
        feats = segment_features(xy[s : e + 1])
        near = float(np.min(r[s : e + 1]))
        feats["jump_prev_m"] = float(prev_r - r[s]) if math.isfinite(prev_r) else 10.0
        feats["jump_next_m"] = float(next_r - r[e]) if math.isfinite(next_r) else 10.0
        feats["range_m"] = near
        out.append(Segment(xy[s : e + 1], s, e, feats))
    return out


def fit_circle(pts: np.ndarray) -> tuple[float, float, float, float]:
    """Algebraic least-squares circle (Kasa): centre x, y, radius, rms residual [m]."""
    x, y = pts[:, 0], pts[:, 1]
    A = np.stack([x, y, np.ones_like(x)], 1)
    b = x * x + y * y
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    rad = math.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0))
    resid = np.hypot(x - cx, y - cy) - rad
    return float(cx), float(cy), rad, float(np.sqrt(np.mean(resid**2)))


def segment_features(pts: np.ndarray) -> dict[str, float]:
    """Arras et al. 2007 geometric features of one segment (points ordered by beam)."""
    n = len(pts)
    c = pts.mean(0)
    med = np.median(pts, 0)
    d = pts - c
    # Line fit by total least squares: residual along the smallest principal axis.
    _, sv, _ = np.linalg.svd(d, full_matrices=False)
    linearity = float(sv[-1] ** 2 / n) if len(sv) > 1 else 0.0
    cx, cy, rad, circ = fit_circle(pts) if n >= 3 else (float(c[0]), float(c[1]), 0.0, 0.0)
    steps = np.hypot(*np.diff(pts, axis=0).T) if n > 1 else np.zeros(1)
    if n >= 3:
        v1, v2 = pts[:-2] - pts[1:-1], pts[2:] - pts[1:-1]
        ang = np.arctan2(v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0], np.sum(v1 * v2, 1))
        a_, b_, c_ = np.hypot(*v1.T), np.hypot(*v2.T), np.hypot(*(pts[2:] - pts[:-2]).T)
        area2 = np.abs(v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0])
        curv = 2 * area2 / np.maximum(a_ * b_ * c_, 1e-12)
        mean_angle, mean_curv = float(np.mean(np.abs(ang))), float(np.mean(curv))
    else:
        mean_angle, mean_curv = math.pi, 0.0
    return {
        "n_points": float(n),
        "std_m": float(np.sqrt(np.mean(np.sum(d**2, 1)))),
        "mad_median_m": float(np.mean(np.hypot(*(pts - med).T))),
        "width_m": float(np.hypot(*(pts[-1] - pts[0]))),
        "linearity_m2": linearity,
        "circularity_m": circ,
        "radius_m": rad,
        "circle_x": cx,
        "circle_y": cy,
        "boundary_length_m": float(steps.sum()),
        "boundary_regularity_m": float(np.std(steps)),
        "mean_curvature": mean_curv,
        "mean_angle_rad": mean_angle,
    }


def _band(v: float, lo: float, hi: float, soft: float) -> float:
    """1 inside [lo, hi], falling linearly to 0 over ``soft`` outside."""
    if v < lo:
        return max(0.0, 1 - (lo - v) / soft)
    if v > hi:
        return max(0.0, 1 - (v - hi) / soft)
    return 1.0


def classify(seg: Segment, p: LegParams) -> Leg | None:
    """A leg (or two legs together) from a segment, or None. Score in [0, 1]."""
    f = seg.features
    # Legs stand out: at least one side jumps far behind (or has no return).
    stand_out = _band(max(f["jump_prev_m"], f["jump_next_m"]), p.min_background_jump_m, 1e9, 0.1)
    if stand_out == 0.0:
        return None
    # A convex arc bulges toward the sensor: the fitted centre is farther than the points.
    c = np.array([f["circle_x"], f["circle_y"]])
    convex = float(np.linalg.norm(c) > np.linalg.norm(seg.points.mean(0)))
    # Round, not straight: a wall piece fits a line better than a small circle.
    roundness = _band(f["circularity_m"], 0.0, 0.012, 0.02)
    straight = f["linearity_m2"] < 1e-5 and f["width_m"] > 0.12
    if straight or convex == 0.0:
        return None
    single = _band(f["radius_m"], *p.leg_radius_m, 0.04) * _band(f["width_m"], *p.leg_width_m, 0.06)
    merged = _band(f["width_m"], *p.merged_width_m, 0.08) * _band(f["radius_m"], 0.08, 0.25, 0.05)
    is_merged = merged > single
    score = stand_out * roundness * max(single, merged)
    if score < p.min_leg_score:
        return None
    rad = min(f["radius_m"], 0.25)
    if is_merged:
        # Both legs: the person's centre is a leg radius behind the segment's centroid.
        m = seg.points.mean(0)
        u = m / max(np.linalg.norm(m), 1e-9)
        cx, cy = m + u * 0.06
    else:
        cx, cy = c
    return Leg(float(cx), float(cy), float(rad), float(score), bool(is_merged))


def detect_legs(
    ranges: np.ndarray,
    angles: np.ndarray,
    mount: tuple[float, float, float],
    p: LegParams,
    range_min_m: float = 0.0,
    on_structure: Callable[[np.ndarray], np.ndarray] | None = None,
    rejected: list[Leg] | None = None,
) -> list[Leg]:
    """Legs in the robot base frame (the scan's ``mount`` is the laser pose in the base).

    ``on_structure(points (N, 2), base frame) -> bool (N,)``: which returns lie on mapped structure;
    leg-shaped segments dropped for it are appended to ``rejected`` (base frame) when given."""
    mx, my, myaw = mount
    cs, sn = math.cos(myaw), math.sin(myaw)
    rot = np.array([[cs, sn], [-sn, cs]])
    legs = []
    for seg in segment_scan(ranges, angles, p, range_min_m):
        leg = classify(seg, p)
        if leg is None:
            continue
        base = Leg(
            mx + cs * leg.x - sn * leg.y,
            my + sn * leg.x + cs * leg.y,
            leg.radius_m,
            leg.score,
            leg.merged,
        )
        if (
            on_structure is not None
            and float(np.mean(on_structure(seg.points @ rot + np.array([mx, my]))))
            >= p.structure_fraction
        ):
            if rejected is not None:
                rejected.append(base)
            continue
        legs.append(base)
    return legs


def pair_legs(legs: list[Leg], p: LegParams) -> list[LegPerson]:
    """People from legs: closest-pair-first pairing of single legs closer than ``max_pair_m``;
    merged and lone legs alone."""
    people = [LegPerson(g.x, g.y, g.score, 2) for g in legs if g.merged]
    single = [g for g in legs if not g.merged]
    used: set[int] = set()
    if len(single) >= 2:
        xy = np.array([[g.x, g.y] for g in single])
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        iu, ju = np.triu_indices(len(single), 1)
        order = np.argsort(d[iu, ju])
        for k in order:
            i, j = int(iu[k]), int(ju[k])
            if d[i, j] > p.max_pair_m:
                break
            if i in used or j in used:
                continue
            used |= {i, j}
            a, b = single[i], single[j]
            people.append(
                LegPerson((a.x + b.x) / 2, (a.y + b.y) / 2, min(1.0, (a.score + b.score) / 2), 2)
            )
    for k, g in enumerate(single):
        if k not in used:
            people.append(LegPerson(g.x, g.y, g.score * p.lone_leg_confidence, 1))
    return people


def detect_people(
    ranges: np.ndarray,
    angles: np.ndarray,
    mount: tuple[float, float, float],
    p: LegParams,
    range_min_m: float = 0.0,
    on_structure: Callable[[np.ndarray], np.ndarray] | None = None,
    rejected: list[Leg] | None = None,
) -> list[LegPerson]:
    """Segment, classify (dropping segments on mapped structure) and pair: people in the base
    frame."""
    return pair_legs(detect_legs(ranges, angles, mount, p, range_min_m, on_structure, rejected), p)
