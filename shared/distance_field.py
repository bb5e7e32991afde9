"""Distance to the nearest obstacle on an occupancy raster: the Euclidean distance transform
(scipy's ``distance_transform_edt``) of the free cells, capped, with bilinear lookups at map
points. nav's timed elastic band keeps the band's poses clear with it; people_tracker aligns a
scan to the walls of the static map along its gradient.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy import ndimage


class DistanceField:
    """Distance [m] from each cell centre to the nearest obstacle cell (row 0 at the bottom of
    the map), at most ``cap_m``. Outside the raster a lookup gives the nearest border cell's
    distance (``outside="nearest"``: a local window) or ``cap_m`` (``"cap"``: a whole map)."""

    def __init__(
        self,
        dist_m: np.ndarray,
        resolution_m: float,
        origin_xy: tuple[float, float],
        cap_m: float,
        outside: Literal["nearest", "cap"] = "nearest",
        obstacle: np.ndarray | None = None,
    ) -> None:
        self.dist_m = dist_m
        self.resolution_m = resolution_m
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.cap_m = cap_m
        self.outside = outside
        self.obstacle = obstacle  # the mask it was made from (for depth_at)
        self._depth_m: np.ndarray | None = None

    @classmethod
    def from_mask(
        cls,
        obstacle: np.ndarray,
        resolution_m: float,
        origin_xy: tuple[float, float],
        cap_m: float = 5.0,
        outside: Literal["nearest", "cap"] = "nearest",
    ) -> DistanceField:
        obstacle = np.asarray(obstacle, bool)
        if obstacle.any():
            d = ndimage.distance_transform_edt(~obstacle) * resolution_m
        else:
            d = np.full(obstacle.shape, cap_m)
        d = np.minimum(d, cap_m).astype(np.float64)
        return cls(d, resolution_m, origin_xy, cap_m, outside, obstacle=obstacle)

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Column and row coordinates of map points, in cell-centre units."""
        c = (xy[:, 0] - self.origin_xy[0]) / self.resolution_m - 0.5
        r = (xy[:, 1] - self.origin_xy[1]) / self.resolution_m - 0.5
        return c, r

    def at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear distances [m] at (N, 2) map points."""
        if self.outside == "cap":
            return self.at_with_gradient(xy)[0]
        c, r = self._cells(xy)
        return ndimage.map_coordinates(self.dist_m, [r, c], order=1, mode="nearest")

    def depth_at(self, xy: np.ndarray) -> np.ndarray:
        """How deep (N, 2) map points lie inside obstacles [m]: bilinear over each obstacle
        cell's distance to the nearest free cell, 0 in free space. ``at`` is 0 anywhere inside,
        so it cannot tell a footprint coming out of a wall from one standing in it; this can.
        Made on the first call (only a footprint in contact needs it); 0 without a mask."""
        if self.obstacle is None:
            return np.zeros(len(xy))
        if self._depth_m is None:
            self._depth_m = ndimage.distance_transform_edt(self.obstacle) * self.resolution_m
        c, r = self._cells(xy)
        return ndimage.map_coordinates(self._depth_m, [r, c], order=1, mode="constant", cval=0.0)

    def at_with_gradient(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances (N,) and their gradients (N, 2) [m/m]; ``cap_m`` and zero where a point's
        bilinear cell is not wholly inside the raster."""
        h, w = self.dist_m.shape
        u, v = self._cells(xy)
        c0, r0 = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        fu, fv = u - c0, v - r0
        ok = (c0 >= 0) & (c0 < w - 1) & (r0 >= 0) & (r0 < h - 1)
        dist = np.full(len(xy), self.cap_m)
        grad = np.zeros((len(xy), 2))
        if ok.any():
            c, r, a, b = c0[ok], r0[ok], fu[ok], fv[ok]
            d = self.dist_m
            d00, d10, d01, d11 = d[r, c], d[r, c + 1], d[r + 1, c], d[r + 1, c + 1]
            dist[ok] = (1 - b) * ((1 - a) * d00 + a * d10) + b * ((1 - a) * d01 + a * d11)
            grad[ok, 0] = ((1 - b) * (d10 - d00) + b * (d11 - d01)) / self.resolution_m
            grad[ok, 1] = ((1 - a) * (d01 - d00) + a * (d11 - d10)) / self.resolution_m
        return dist, grad
