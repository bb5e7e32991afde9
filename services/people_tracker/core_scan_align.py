"""Scan-to-map alignment for the static-map filter: the small rigid correction that puts the
current scan's wall returns onto the walls of the static map.

Why: the wall filter drops detections within ``wall_margin_m`` of a mapped wall, but the scan is
placed with the localizer's pose, and a localizer (AMCL) is a few centimetres and about a degree
off. One degree moves a wall 9 cm at 5 m: the corner of a desk, a door jamb, a wall seen at a
grazing angle come out *beside* their mapped cells, past the margin, and become people. The
correction is estimated from the scan itself, every scan.

Method: point-to-distance-field registration (as the likelihood-field model of Thrun et al.,
*Probabilistic Robotics* 6.4, minimised by Gauss-Newton as in Kohlbrecher et al.'s Hector SLAM
scan matcher). ``D`` is the Euclidean distance to the nearest wall cell (scipy's exact EDT),
bilinearly interpolated with its gradient. The residual of a return is ``D(delta(p))``; only
returns near a wall take part (trimmed at ``inlier_m``, shrinking over the iterations: people,
carts and unmapped clutter are outliers), weighted by Huber, and a Gaussian prior on the
correction (``prior_xy_m``, ``prior_yaw_rad``: the localizer's typical error) keeps directions
the walls do not constrain (along a corridor) at zero. The correction is refused (identity) when
too few returns support it or it would not lower the trimmed cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.distance_field import DistanceField
from shared.geometry import SE2


@dataclass(frozen=True)
class AlignParams:
    max_points: int = 360  # returns used (evenly subsampled)
    iterations: int = 8
    inlier_m: tuple[float, float] = (0.35, 0.12)  # trimming distance, first -> last iteration
    huber_m: float = 0.05
    prior_xy_m: float = 0.15
    prior_yaw_rad: float = 0.04
    max_xy_m: float = 0.4  # larger corrections are refused: the localizer is lost, not a bit off
    max_yaw_rad: float = 0.08
    min_inliers: int = 30


def align_scan(
    field: DistanceField,
    points: np.ndarray,
    sensor_xy: tuple[float, float],
    p: AlignParams | None = None,
    init: SE2 | None = None,
) -> tuple[SE2, int]:
    """Correction ``delta`` (map -> map) with ``delta.apply(points)`` on the walls; and its inlier
    count.

    ``points`` are the scan's returns (N, 2) in the map frame as placed with the localizer's pose;
    the rotation is about ``sensor_xy``. ``init``: the previous scan's correction (a localizer's
    error changes slowly), the start of the search; the prior stays centred on no correction, so
    what the walls do not constrain (along a corridor) decays back to zero. Identity and 0
    when the scan does not support a correction."""
    p = p or AlignParams()
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if len(pts) > p.max_points:
        pts = pts[np.linspace(0, len(pts) - 1, p.max_points).astype(np.int64)]
    if len(pts) < p.min_inliers:
        return SE2(0.0, 0.0, 0.0), 0
    o = np.asarray(sensor_xy, np.float64)
    rel = pts - o
    x = np.zeros(3)  # tx, ty, yaw about the sensor: q = R(yaw) (p - o) + o + t
    if init is not None:  # delta(p) = R p + T  ->  t = R o + T - o
        ci, si = math.cos(init.yaw), math.sin(init.yaw)
        x = np.array(
            [ci * o[0] - si * o[1] + init.x - o[0], si * o[0] + ci * o[1] + init.y - o[1], init.yaw]
        )
    x_prior = np.zeros(
        3
    )  # the prior stays at no correction: directions the walls leave free must not drift
    prior = np.diag([1 / p.prior_xy_m**2, 1 / p.prior_xy_m**2, 1 / p.prior_yaw_rad**2])
    d0, _ = field.at_with_gradient(pts)
    base_in = d0 < p.inlier_m[-1]
    cost0 = float(np.sum(np.minimum(d0, p.inlier_m[-1]) ** 2))
    n_in = 0
    for it in range(p.iterations):
        f = it / max(p.iterations - 1, 1)
        trim = p.inlier_m[0] + f * (p.inlier_m[1] - p.inlier_m[0])
        c, s = math.cos(x[2]), math.sin(x[2])
        q = o + rel @ np.array([[c, s], [-s, c]]) + x[:2]
        d, g = field.at_with_gradient(q)
        inl = d < trim
        n_in = int(np.count_nonzero(inl))
        if n_in < p.min_inliers:
            return SE2(0.0, 0.0, 0.0), 0
        dq = q[inl] - o - x[:2]  # rotated relative vectors
        J = np.column_stack([g[inl, 0], g[inl, 1], -g[inl, 0] * dq[:, 1] + g[inl, 1] * dq[:, 0]])
        r = d[inl]
        wgt = np.where(r <= p.huber_m, 1.0, p.huber_m / np.maximum(r, 1e-9))
        sigma2 = (0.03) ** 2  # scan noise + raster
        H = (J * wgt[:, None]).T @ J / sigma2 + prior
        b = (J * wgt[:, None]).T @ r / sigma2 + prior @ (x - x_prior)
        step = np.linalg.solve(H, -b)
        x = x + step
        if np.max(np.abs(step)) < 1e-4:
            break
    c, s = math.cos(x[2]), math.sin(x[2])
    t = o + x[:2] - np.array([c * o[0] - s * o[1], s * o[0] + c * o[1]])
    if abs(x[2]) > p.max_yaw_rad or math.hypot(x[0], x[1]) > p.max_xy_m:  # sensor shift
        return SE2(0.0, 0.0, 0.0), 0
    q = o + rel @ np.array([[c, s], [-s, c]]) + x[:2]
    d1, _ = field.at_with_gradient(q)
    if float(np.sum(np.minimum(d1, p.inlier_m[-1]) ** 2)) > cost0 or np.count_nonzero(
        d1 < p.inlier_m[-1]
    ) < np.count_nonzero(base_in):
        return SE2(0.0, 0.0, 0.0), 0
    return SE2(float(t[0]), float(t[1]), float(x[2])), n_in
