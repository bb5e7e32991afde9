"""The analytic Jacobian of the timed elastic band's residuals (``core_teb._BandProblem``).

Finite differences over the band's sparsity cost one residual evaluation per column group and
scipy's sparse bookkeeping on every iteration (two thirds of a TEB cycle); every edge here has a
closed-form derivative, as in TEB's g2o edges. Rows follow ``_BandProblem.residuals`` exactly;
columns are the inner poses (x, y, theta), then every dT. A hinge (``max(., 0)``, a limit
penalty) contributes its active side's derivative; the bilinear distance field its cell's
gradient. Pure: numpy and scipy.sparse only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import sparse

from shared.geometry import segment_offsets, wrap_angle

if TYPE_CHECKING:
    from services.nav.core_teb import _BandProblem


class _Triplets:
    """COO entries of one block of rows; entries on the fixed first and last poses are dropped."""

    def __init__(self, n: int) -> None:
        self.n, self.m = n, n - 2
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []

    def pose(self, rows: np.ndarray, pose: np.ndarray, comp: int, vals: np.ndarray) -> None:
        keep = (pose >= 1) & (pose <= self.n - 2)
        self.rows.append(rows[keep])
        self.cols.append(3 * (pose[keep] - 1) + comp)
        self.vals.append(np.broadcast_to(vals, rows.shape)[keep])

    def dt(self, rows: np.ndarray, j: np.ndarray, vals: np.ndarray) -> None:
        self.rows.append(rows)
        self.cols.append(3 * self.m + j)
        self.vals.append(np.broadcast_to(vals, rows.shape))

    def matrix(self, n_rows: int) -> sparse.csr_matrix:
        shape = (n_rows, 3 * self.m + self.n - 1)
        if not self.rows:
            return sparse.csr_matrix(shape)
        return sparse.csr_matrix(
            (np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))),
            shape=shape,
        )


def _hinge(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Derivative of ``core_teb._penalty``: +1 above ``hi``, -1 below ``lo``, 0 between."""
    return (x > hi).astype(float) - (x < lo).astype(float)


def _interleave(a: sparse.csr_matrix, b: sparse.csr_matrix) -> sparse.csr_matrix:
    """Rows a0, b0, a1, b1, ... (the residuals' ``column_stack(...).ravel()`` order)."""
    k = a.shape[0]
    order = np.empty(2 * k, np.int64)
    order[0::2], order[1::2] = np.arange(k), k + np.arange(k)
    return sparse.vstack([a, b], format="csr")[order]


def _rates(p: _BandProblem, Q: np.ndarray, T: np.ndarray, d: np.ndarray, proj: np.ndarray):
    """v, w of every interval and their Jacobians (dv, dw), unweighted."""
    n = p.n
    j = np.arange(n - 1)
    dist = np.hypot(d[:, 0], d[:, 1])
    sgn = np.where(proj >= 0, 1.0, -1.0)
    v = sgn * dist / T
    w = wrap_angle(np.diff(Q[:, 2])) / T
    ux = np.where(dist > 1e-12, d[:, 0] / np.maximum(dist, 1e-12), 0.0)
    uy = np.where(dist > 1e-12, d[:, 1] / np.maximum(dist, 1e-12), 0.0)
    dv, dw = _Triplets(n), _Triplets(n)
    dv.pose(j, j + 1, 0, sgn * ux / T)
    dv.pose(j, j + 1, 1, sgn * uy / T)
    dv.pose(j, j, 0, -sgn * ux / T)
    dv.pose(j, j, 1, -sgn * uy / T)
    dv.dt(j, j, -v / T)
    dw.pose(j, j + 1, 2, 1.0 / T)
    dw.pose(j, j, 2, -1.0 / T)
    dw.dt(j, j, -w / T)
    return v, w, dv.matrix(n - 1), dw.matrix(n - 1)


def _acceleration(p: _BandProblem, T, v, w, dv, dw) -> tuple[sparse.csr_matrix, ...]:
    """Weighted Jacobians of the linear and angular acceleration edges."""
    c, n = p.cfg, p.n
    tt = np.concatenate([[T[0]], T])
    half = 0.5 * (tt[:-1] + tt[1:])
    dhalf = _Triplets(n)
    j = np.arange(n - 1)
    dhalf.dt(j[:1], j[:1], np.ones(1))  # half_0 = T_0
    dhalf.dt(j[1:], j[1:] - 1, np.full(n - 2, 0.5))
    dhalf.dt(j[1:], j[1:], np.full(n - 2, 0.5))
    dh = dhalf.matrix(n - 1)
    shift = sparse.eye(n - 1, k=-1, format="csr")  # row j takes row j - 1 (row 0: the constant v0)
    out = []
    for rate, first, jac, lim in (
        (v, p.v0, dv, c.acc_lim_mps2),
        (w, p.w0, dw, c.acc_lim_w_rps2),
    ):
        acc = np.diff(np.concatenate([[first], rate])) / half
        a = p.sw["w_acceleration"] * _hinge(acc, -lim, lim)
        out.append(sparse.diags(a / half) @ (jac - shift @ jac) - sparse.diags(a * acc / half) @ dh)
    return out[0], out[1]


def _kinematics(p: _BandProblem, Q, d, proj) -> sparse.csr_matrix:
    """Weighted Jacobian of the non-holonomic and forward-drive edges, interleaved."""
    n, sw = p.n, p.sw
    j = np.arange(n - 1)
    c, s = np.cos(Q[:, 2]), np.sin(Q[:, 2])
    cs, ss = c[:-1] + c[1:], s[:-1] + s[1:]
    k = sw["w_kinematics"]
    kin = _Triplets(n)
    kin.pose(j, j + 1, 0, -k * ss)
    kin.pose(j, j, 0, k * ss)
    kin.pose(j, j + 1, 1, k * cs)
    kin.pose(j, j, 1, -k * cs)
    kin.pose(j, j, 2, k * (-s[:-1] * d[:, 1] - c[:-1] * d[:, 0]))
    kin.pose(j, j + 1, 2, k * (-s[1:] * d[:, 1] - c[1:] * d[:, 0]))
    f = -sw["w_forward"] * (proj < 0)  # d max(-proj, 0) = -d proj where proj < 0
    fwd = _Triplets(n)
    fwd.pose(j, j + 1, 0, f * c[:-1])
    fwd.pose(j, j, 0, -f * c[:-1])
    fwd.pose(j, j + 1, 1, f * s[:-1])
    fwd.pose(j, j, 1, -f * s[:-1])
    fwd.pose(j, j, 2, f * (-s[:-1] * d[:, 0] + c[:-1] * d[:, 1]))
    return _interleave(kin.matrix(n - 1), fwd.matrix(n - 1))


def _segment_direction(pts: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Unit vectors of ``segment_offsets`` (the gradient of the path distance); zero on
    the path."""
    diff = segment_offsets(pts, path)
    norm = np.hypot(diff[:, 0], diff[:, 1])
    return np.where(norm[:, None] > 1e-12, diff / np.maximum(norm, 1e-12)[:, None], 0.0)


def _clearance(p: _BandProblem, Q: np.ndarray) -> sparse.csr_matrix:
    """Weighted Jacobian of the obstacle, inflation and path edges (per inner pose, its circles'
    obstacle rows, their inflation rows, then the path row), then the people edges."""
    c, sw, n, m = p.cfg, p.sw, p.n, p.n - 2
    offsets = tuple(c.circle_offsets_m) or (0.0,)
    K = len(offsets)
    per = 2 * K + 1
    inner = Q[1:-1]
    ci, si = np.cos(inner[:, 2]), np.sin(inner[:, 2])
    pose = np.arange(1, n - 1)
    q = np.arange(m)
    out = _Triplets(n)
    for k, o in enumerate(offsets):
        pts = np.column_stack([inner[:, 0] + o * ci, inner[:, 1] + o * si])
        # off the raster the two lookups differ, but the gradient there is zero anyway
        dist, g = p.field.at_with_gradient(pts)
        dobs = dist - c.circle_radius_m
        dth = g[:, 0] * (-o * si) + g[:, 1] * (o * ci)
        for row0, weight, limit in (
            (k, sw["w_obstacle"], c.min_obstacle_dist_m),
            (K + k, sw["w_inflation"], c.inflation_dist_m),
        ):
            a = -weight * (limit - dobs > 0)
            rows = q * per + row0
            out.pose(rows, pose, 0, a * g[:, 0])
            out.pose(rows, pose, 1, a * g[:, 1])
            out.pose(rows, pose, 2, a * dth)
    u = _segment_direction(inner[:, :2], p.path_xy)
    rows = q * per + 2 * K
    out.pose(rows, pose, 0, sw["w_path"] * u[:, 0])
    out.pose(rows, pose, 1, sw["w_path"] * u[:, 1])
    base = m * per
    for i, (px, py, pvx, pvy) in enumerate(p.people):
        dx, dy = inner[:, 0] - (px + pvx * p.t_fixed), inner[:, 1] - (py + pvy * p.t_fixed)
        dp = np.hypot(dx, dy)
        a = -sw["w_people"] * (c.min_people_dist_m - dp > 0) / np.maximum(dp, 1e-9)
        rows = base + i * m + q
        out.pose(rows, pose, 0, a * dx)
        out.pose(rows, pose, 1, a * dy)
    return out.matrix(base + len(p.people) * m)


def band_jacobian(p: _BandProblem, z: np.ndarray) -> sparse.csr_matrix:
    """d residuals / d z at ``z`` (sparse, rows as ``p.residuals(z)``)."""
    c, sw, n = p.cfg, p.sw, p.n
    Q, T = p.unpack(z)
    d = np.diff(Q[:, :2], axis=0)
    proj = np.cos(Q[:-1, 2]) * d[:, 0] + np.sin(Q[:-1, 2]) * d[:, 1]
    time = _Triplets(n)
    j = np.arange(n - 1)
    time.dt(j, j, np.full(n - 1, sw["w_time"]))
    v, w, dv, dw = _rates(p, Q, T, d, proj)
    av = sw["w_velocity"] * _hinge(v, -c.v_back_max_mps, p.vmax)
    aw = sw["w_velocity"] * _hinge(w, -c.w_max_rps, c.w_max_rps)
    velocity = _interleave(sparse.diags(av) @ dv, sparse.diags(aw) @ dw)
    acc_v, acc_w = _acceleration(p, T, v, w, dv, dw)
    return sparse.vstack(
        [
            time.matrix(n - 1),
            velocity,
            _interleave(acc_v.tocsr(), acc_w.tocsr()),
            _kinematics(p, Q, d, proj),
            _clearance(p, Q),
        ],
        format="csr",
    )
