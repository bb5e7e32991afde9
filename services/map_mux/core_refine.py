"""Automatic refinement of a floor alignment on the maps themselves: point-to-line ICP.

Method: iterative closest point with the point-to-line error metric (Chen & Medioni 1991;
Censi 2008 for the 2D form), on the occupied cells of both occupancy grids. The target's
occupied cell centres go into a k-d tree; each target point's normal is the minor axis of its
k nearest neighbours (PCA). Each iteration pairs every (subsampled) source wall point with its
nearest target wall point within a correspondence distance that shrinks from
``max_correspondence_m`` to ``min_correspondence_m``, weights the pairs with a Huber kernel,
and solves the linearised 3x3 Gauss-Newton system for (d_yaw, dx, dy). Seeded by the feature
fit (closed form or RANSAC), it converges to a fraction of a cell where the walls overlap.

A guard keeps a bad refinement from replacing a good seed: when too few wall points find a
partner, or the result moves farther from the seed than ``max_shift_m`` / ``max_turn_rad``,
``RefineResult.accepted`` is False and callers keep the seed.

``move_map`` resamples a grid into a new frame by a known rigid transform (nearest cell), the
ground truth of the refinement tests and the bench.

Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from shared.geometry import SE2, wrap_angle
from shared.rosmap import FloorMap


@dataclass(frozen=True)
class RefineParams:
    occupied_threshold: int = 65
    max_source_points: int = 12000
    normal_neighbours: int = 8
    max_correspondence_m: float = 1.0
    min_correspondence_m: float = 0.15
    shrink: float = 0.7  # correspondence distance factor per outer round
    huber_m: float = 0.05
    max_iterations: int = 60
    converged_m: float = 1e-4  # stop when a step moves points by less than this
    min_inlier_fraction: float = 0.2
    max_shift_m: float = 2.0
    max_turn_rad: float = math.radians(10.0)


@dataclass
class RefineResult:
    transform: SE2
    seed: SE2
    iterations: int
    inlier_fraction: float  # share of source wall points with a partner at the final distance
    rms_m: float  # RMS point-to-line distance of those pairs
    accepted: bool
    reason: str = ""


def occupied_points(fm: FloorMap, threshold: int = 65) -> np.ndarray:
    """(N, 2) world coordinates of the occupied cell centres of a floor map."""
    rc = np.argwhere(fm.grid >= threshold)
    return fm.cell_to_world(rc) if len(rc) else np.zeros((0, 2))


class WallModel:
    """The target floor's wall points, k-d tree and normals (build once, refine many)."""

    def __init__(self, points: np.ndarray, neighbours: int = 8) -> None:
        if len(points) < neighbours + 1:
            raise ValueError(
                f"a wall model needs at least {neighbours + 1} occupied cells, got {len(points)}"
            )
        self.points = np.asarray(points, float)
        self.tree = cKDTree(self.points)
        _, idx = self.tree.query(self.points, k=neighbours + 1)
        nb = self.points[idx]  # (M, k+1, 2)
        d = nb - nb.mean(axis=1, keepdims=True)
        cxx = np.mean(d[..., 0] ** 2, axis=1)
        cyy = np.mean(d[..., 1] ** 2, axis=1)
        cxy = np.mean(d[..., 0] * d[..., 1], axis=1)
        major = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
        self.normals = np.stack([-np.sin(major), np.cos(major)], axis=1)
        tr = cxx + cyy
        det = cxx * cyy - cxy**2
        disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0))
        lmax, lmin = tr / 2 + disc, tr / 2 - disc
        self.linearity = np.where(lmax > 0, 1 - lmin / np.maximum(lmax, 1e-12), 0.0)


def _subsample(points: np.ndarray, n_max: int) -> np.ndarray:
    if len(points) <= n_max:
        return points
    step = int(math.ceil(len(points) / n_max))
    return points[::step]


def refine_icp(
    src_points: np.ndarray, target: WallModel, seed: SE2, params: RefineParams = RefineParams()
) -> RefineResult:
    """Point-to-line ICP of source wall points onto the target wall model, from ``seed``."""
    p = params
    src = _subsample(np.asarray(src_points, float), p.max_source_points)
    if len(src) < 10:
        return RefineResult(
            seed, seed, 0, 0.0, 0.0, False, f"only {len(src)} occupied cells in the source map"
        )
    t = seed
    max_d = p.max_correspondence_m
    it = 0
    frac, rms = 0.0, 0.0
    while it < p.max_iterations:
        it += 1
        q = t.apply(src)
        dist, idx = target.tree.query(q, distance_upper_bound=max_d)
        ok = np.isfinite(dist)
        frac = float(ok.mean())
        if ok.sum() < 10:
            return RefineResult(
                seed, seed, it, frac, 0.0, False, "no wall points overlap after the seed transform"
            )
        qi, n = q[ok], target.normals[idx[ok]]
        r = np.sum((qi - target.points[idx[ok]]) * n, axis=1)
        a = np.abs(r)
        w = (
            np.where(a <= p.huber_m, 1.0, p.huber_m / np.maximum(a, 1e-12))
            * target.linearity[idx[ok]]
        )
        jac = np.stack([n[:, 1] * qi[:, 0] - n[:, 0] * qi[:, 1], n[:, 0], n[:, 1]], axis=1)
        h = (jac * w[:, None]).T @ jac
        g = (jac * w[:, None]).T @ r
        try:
            step = -np.linalg.solve(h + 1e-9 * np.eye(3), g)
        except np.linalg.LinAlgError:
            break
        t = SE2(float(step[1]), float(step[2]), float(step[0])) @ t
        rms = float(np.sqrt(np.sum(w * r**2) / max(np.sum(w), 1e-12)))
        moved = abs(step[0]) * 50.0 + math.hypot(step[1], step[2])  # 50 m lever arm for rotation
        if moved < p.converged_m:
            if max_d <= p.min_correspondence_m + 1e-12:
                break
            max_d = max(p.min_correspondence_m, max_d * p.shrink)
        elif it % 8 == 0:
            max_d = max(p.min_correspondence_m, max_d * p.shrink)
    shift = math.hypot(*(t.apply(src.mean(axis=0)) - seed.apply(src.mean(axis=0))))
    turn = abs(float(wrap_angle(t.yaw - seed.yaw)))
    if frac < p.min_inlier_fraction:
        return RefineResult(
            seed,
            seed,
            it,
            frac,
            rms,
            False,
            f"only {frac:.0%} of wall points overlap (need {p.min_inlier_fraction:.0%})",
        )
    if shift > p.max_shift_m or turn > p.max_turn_rad:
        return RefineResult(
            seed,
            seed,
            it,
            frac,
            rms,
            False,
            f"refinement moved {shift:.2f} m / {math.degrees(turn):.1f} deg from the feature "
            "fit; kept the feature fit",
        )
    return RefineResult(t, seed, it, frac, rms, True)


def refine_maps(
    src_map: FloorMap, dst_map: FloorMap, seed: SE2, params: RefineParams = RefineParams()
) -> RefineResult:
    """Refine ``seed`` (src floor -> dst floor) on the two maps' occupied cells.

    The map with fewer wall cells is matched onto the other (and the result inverted when that
    is the target), so walls present on one floor only do not count against the overlap.
    """
    src_pts = occupied_points(src_map, params.occupied_threshold)
    dst_pts = occupied_points(dst_map, params.occupied_threshold)
    if len(src_pts) > len(dst_pts) and len(dst_pts) >= 10:
        r = refine_icp(
            dst_pts, WallModel(src_pts, params.normal_neighbours), seed.inverse(), params
        )
        return RefineResult(
            r.transform.inverse(),
            seed,
            r.iterations,
            r.inlier_fraction,
            r.rms_m,
            r.accepted,
            r.reason,
        )
    return refine_icp(src_pts, WallModel(dst_pts, params.normal_neighbours), seed, params)


# ---------------------------------------------------------------------------------------------
def move_map(fm: FloorMap, t: SE2, margin_m: float = 1.0) -> FloorMap:
    """The same floor expressed in a new frame: ``p_new = t(p_old)``, resampled to the nearest cell.

    The new grid has the same resolution, an axis-aligned bounding box of the moved map (plus
    ``margin_m``) and -1 where nothing of the old map falls.
    """
    import cv2

    res = fm.resolution_m
    xmin, xmax, ymin, ymax = fm.extent()
    corners = t.apply(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]))
    lo = corners.min(axis=0) - margin_m
    hi = corners.max(axis=0) + margin_m
    w, h = int(math.ceil((hi[0] - lo[0]) / res)), int(math.ceil((hi[1] - lo[1]) / res))
    # new cell (c, r) centre -> world_new -> world_old = t^-1 -> old cell coords (c', r').
    inv = t.inverse()
    c, s = math.cos(inv.yaw), math.sin(inv.yaw)
    # world_new = lo + ((c, r) + 0.5) * res; old col = (x_old - ox) / res - 0.5
    a = np.array([[c, -s], [s, c]])
    off_new = lo + 0.5 * res
    b = (a @ off_new + np.array([inv.x, inv.y]) - np.array(fm.origin[:2])) / res - 0.5
    m = np.hstack([a, b[:, None]]).astype(np.float64)
    src = np.ascontiguousarray(fm.grid).view(np.uint8)
    out = cv2.warpAffine(
        src,
        m,
        (w, h),
        flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=255,
    )
    return FloorMap(
        out.view(np.int8),
        res,
        (float(lo[0]), float(lo[1]), 0.0),
        source=f"{fm.source} moved by {t}",
    )
