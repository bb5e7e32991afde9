"""Planar ray casting for the simulator's lidar and camera.

- ``cast_grid``: rays through an occupancy grid by sphere tracing (Hart 1996, "Sphere tracing:
  a geometric method for the antialiased ray tracing of implicit surfaces") over a precomputed
  Euclidean distance transform of the free space (scipy's exact EDT, Maurer et al. 2003). Each
  step advances a ray by the clearance around it, so a beam crosses open space in a handful of
  steps; near a wall the step falls to half a cell, and the hit is refined by bisection to a few
  millimetres. All beams advance together as numpy vectors; beams that finished drop out.
- ``cast_segments``: exact ray/segment intersection (doors, car walls), vectorised N x M.
- ``cast_circles``: exact ray/circle intersection (legs, other robots), vectorised N x K.

Grids follow ``FloorMap``: ``blocked[r, c]`` with row 0 at the bottom (y = origin y), cell (r, c)
spanning x in [ox + c*res, ox + (c+1)*res). Ranges are metres from (x, y); ``inf`` = no hit
within ``max_range_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

_MIN_STEP_CELLS = 0.5  # smallest sphere-tracing step [cells]
_SAFETY_CELLS = 1.5  # EDT is centre-to-centre: a point may be this much closer to a blocked square
_SMALL_CELLS = 3.0  # below this clearance a beam marches densely instead of sphere stepping
_DENSE_SAMPLES = 32  # samples per dense chunk
_DENSE_STEP_CELLS = 0.5  # spacing of dense samples [cells]
_BISECT = 4  # bisection steps refining a hit (0.5 cell / 16 = 1.6 mm at 5 cm)
_BORDER = int(math.ceil(_DENSE_SAMPLES * _DENSE_STEP_CELLS)) + 2  # padding ring [cells], "outside"


@dataclass
class GridCaster:
    """A grid prepared once for many casts.

    ``step_cells`` is the padded step field, flat: clearance in cells where free, 0 where
    blocked, -1 in a border ring outside the grid (a ray reaching it leaves the map: no hit).
    The ring is wide enough that no dense chunk can jump past it, so no bounds checks are needed.
    """

    blocked: np.ndarray
    resolution_m: float
    origin_xy: tuple[float, float]
    step_cells: np.ndarray  # float32 ((H + 2B) * (W + 2B),)
    padded_shape: tuple[int, int]

    @classmethod
    def build(
        cls, blocked: np.ndarray, resolution_m: float, origin_xy: tuple[float, float]
    ) -> GridCaster:
        blocked = np.asarray(blocked, dtype=bool)
        if blocked.ndim != 2 or blocked.size == 0:
            raise ValueError(
                f"blocked must be a non-empty 2-D bool grid, got shape {blocked.shape}"
            )
        if not resolution_m > 0:
            raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
        h, w = blocked.shape
        b = _BORDER
        pad = np.ones((h + 2 * b, w + 2 * b), bool)
        pad[b:-b, b:-b] = blocked
        dist = ndimage.distance_transform_edt(~pad).astype(np.float32)
        step = np.maximum(dist - _SAFETY_CELLS, _MIN_STEP_CELLS).astype(np.float32)
        step[pad] = 0.0
        outside = np.ones(pad.shape, bool)
        outside[b:-b, b:-b] = False
        step[outside] = -1.0
        return cls(
            blocked,
            float(resolution_m),
            (float(origin_xy[0]), float(origin_xy[1])),
            step.ravel(),
            pad.shape,
        )

    def cast(self, x: float, y: float, angles: np.ndarray, max_range_m: float) -> np.ndarray:
        """Ranges [m] (float64, (N,)) of rays from (x, y) at ``angles`` [rad]; inf where no hit."""
        angles = np.asarray(angles, dtype=np.float64).ravel()
        res = self.resolution_m
        w2 = self.padded_shape[1]
        px0 = (x - self.origin_xy[0]) / res + _BORDER  # ray origin in padded cell units
        py0 = (y - self.origin_xy[1]) / res + _BORDER
        max_t = max_range_m / res
        n = angles.size
        out = np.full(n, np.inf)
        h, w = self.blocked.shape
        if n == 0 or not (_BORDER <= px0 < _BORDER + w and _BORDER <= py0 < _BORDER + h):
            return out  # outside the grid: nothing to see
        step = self.step_cells
        if step[int(py0) * w2 + int(px0)] == 0.0:
            out[:] = 0.0  # inside an obstacle
            return out
        ks = (np.arange(0, _DENSE_SAMPLES + 1) * _DENSE_STEP_CELLS)[None, :]
        dx, dy = np.cos(angles), np.sin(angles)
        idx = np.arange(n)
        t = np.zeros(n)
        while idx.size:
            s = step[(py0 + dy * t).astype(np.int64) * w2 + (px0 + dx * t).astype(np.int64)]
            small = s < _SMALL_CELLS
            t = np.where(small, t, t + s)  # sphere step where the clearance is large
            done = t > max_t
            si = np.flatnonzero(small & ~done)
            if si.size:  # dense chunk: samples t, t + ds, ... ; the first one <= 0 ends the beam
                tt = t[si, None] + ks
                v = step[
                    (py0 + dy[si, None] * tt).astype(np.int64) * w2
                    + (px0 + dx[si, None] * tt).astype(np.int64)
                ]
                stop = v <= 0.0
                ended = stop.any(axis=1)
                first = stop.argmax(axis=1)
                hit_rows = np.flatnonzero(ended & (v[np.arange(si.size), first] == 0.0))
                if hit_rows.size:
                    gi = si[hit_rows]
                    th = tt[hit_rows, first[hit_rows]]
                    out[idx[gi]] = (
                        self._refine(
                            px0, py0, dx[gi], dy[gi], np.maximum(th - _DENSE_STEP_CELLS, 0.0), th
                        )
                        * res
                    )
                done[si[ended]] = True
                t[si[~ended]] = tt[~ended, -1]
            if done.any():
                keep = ~done
                idx, dx, dy, t = idx[keep], dx[keep], dy[keep], t[keep]
        out[out > max_range_m] = np.inf
        return out

    def _refine(
        self, px0: float, py0: float, dx: np.ndarray, dy: np.ndarray, lo: np.ndarray, hi: np.ndarray
    ) -> np.ndarray:
        """Bisect between a free point (lo) and a blocked point (hi) along each ray: first
        blocked t."""
        w2 = self.padded_shape[1]
        for _ in range(_BISECT):
            mid = 0.5 * (lo + hi)
            b = (
                self.step_cells[
                    (py0 + dy * mid).astype(np.int64) * w2 + (px0 + dx * mid).astype(np.int64)
                ]
                == 0.0
            )
            hi = np.where(b, mid, hi)
            lo = np.where(b, lo, mid)
        return 0.5 * (lo + hi)


_CACHE: dict[tuple, GridCaster] = {}


def _caster_for(
    blocked: np.ndarray, resolution_m: float, origin_xy: tuple[float, float]
) -> GridCaster:
    """Reuse the distance transform for the same grid object (callers keep their grid)."""
    key = (
        id(blocked),
        blocked.shape,
        float(resolution_m),
        float(origin_xy[0]),
        float(origin_xy[1]),
    )
    c = _CACHE.get(key)
    if c is None or c.blocked is not blocked:
        if len(_CACHE) > 32:
            _CACHE.clear()
        c = GridCaster.build(blocked, resolution_m, origin_xy)
        c.blocked = blocked  # keep identity for the cache check
        _CACHE[key] = c
    return c


def cast_grid(
    blocked: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    x: float,
    y: float,
    angles: np.ndarray,
    max_range_m: float,
) -> np.ndarray:
    """Ranges [m] of rays from (x, y) through a bool grid (rows bottom-first); inf = no hit.

    The distance transform is computed once per grid object and cached; for a grid that
    changes in place, build a ``GridCaster`` yourself after each change.
    """
    return _caster_for(blocked, resolution_m, origin_xy).cast(x, y, angles, max_range_m)


def cast_segments(
    segments: np.ndarray, x: float, y: float, angles: np.ndarray, max_range_m: float
) -> np.ndarray:
    """Ranges [m] of rays from (x, y) to the nearest of ``segments`` (M, 2, 2); inf = no hit."""
    angles = np.asarray(angles, dtype=np.float64).ravel()
    out = np.full(angles.size, np.inf)
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    if seg.shape[0] == 0 or angles.size == 0:
        return out
    dx = np.cos(angles)[:, None]
    dy = np.sin(angles)[:, None]
    ax = seg[None, :, 0, 0] - x
    ay = seg[None, :, 0, 1] - y
    ex = (seg[:, 1, 0] - seg[:, 0, 0])[None, :]
    ey = (seg[:, 1, 1] - seg[:, 0, 1])[None, :]
    # Solve t*d = a + u*e:  t = (a x e) / (d x e),  u = (a x d) / (d x e)
    den = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ax * ey - ay * ex) / den
        u = (ax * dy - ay * dx) / den
    ok = (np.abs(den) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1) & (t <= max_range_m)
    t = np.where(ok, t, np.inf)
    return t.min(axis=1)


def cast_circles(
    centers: np.ndarray,
    radii: np.ndarray,
    x: float,
    y: float,
    angles: np.ndarray,
    max_range_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Ranges [m] to the nearest circle and its index (-1 = none) for rays from (x, y)."""
    angles = np.asarray(angles, dtype=np.float64).ravel()
    n = angles.size
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(radii, dtype=np.float64).ravel()
    if r.size != c.shape[0]:
        raise ValueError(f"cast_circles: {c.shape[0]} centres but {r.size} radii")
    if c.shape[0] == 0 or n == 0:
        return np.full(n, np.inf), np.full(n, -1, np.int64)
    ox = c[:, 0] - x
    oy = c[:, 1] - y
    # Cull circles beyond range or behind/away from every ray cheaply by distance.
    near = np.hypot(ox, oy) - r <= max_range_m
    if not near.any():
        return np.full(n, np.inf), np.full(n, -1, np.int64)
    kept = np.flatnonzero(near)
    ox, oy, rr = ox[kept], oy[kept], r[kept]
    dx = np.cos(angles)[:, None]
    dy = np.sin(angles)[:, None]
    b = dx * ox[None, :] + dy * oy[None, :]  # projection of centre on the ray
    cc = ox * ox + oy * oy - rr * rr  # > 0 when the origin is outside the circle
    disc = b * b - cc[None, :]
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
    t = b - sq
    inside = cc[None, :] <= 0
    t = np.where(inside, 0.0, t)
    valid = (disc >= 0) & (t >= 0) & (t <= max_range_m)
    t = np.where(valid, t, np.inf)
    j = np.argmin(t, axis=1)
    best = t[np.arange(n), j]
    hit = np.where(np.isfinite(best), kept[j], -1)
    return best, hit.astype(np.int64)
