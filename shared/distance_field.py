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
    ) -> None:
        self.dist_m = dist_m
        self.resolution_m = resolution_m
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.cap_m = cap_m
        self.outside = outside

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
        return cls(np.minimum(d, cap_m).astype(np.float64), resolution_m, origin_xy, cap_m, outside)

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
