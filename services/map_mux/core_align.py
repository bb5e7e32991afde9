"""Floor-map alignment from named feature points (paper section III.C, eq. 6-11), three ways.

All three minimise (or robustly minimise) the paper's cost

    J(alpha, delta) = sum_i (x_hat_i - x_bar_i)^2 + (y_hat_i - y_bar_i)^2          (7)

over the rigid transform of the source floor's feature points into the target floor's frame.

- ``align_pso``: particle swarm optimisation exactly as the paper (Kennedy & Eberhart 1995,
  with the inertia weight of Shi & Eberhart 1998): 100 particles over (alpha, dx, dy) within
  the bounds (9)-(11), vectorised numpy, returning the best J per iteration as a trace.
- ``align_closed``: the closed-form least-squares minimiser of the same J (Kabsch / Umeyama
  without scale, ``shared.geometry.fit_rigid_2d``): exact, in microseconds.
- ``align_ransac``: RANSAC (Fischler & Bolles 1981) over 2-point hypotheses with MSAC scoring
  and a local re-fit on the consensus set, so one mislabelled feature does not spoil the fit.

Conventions. The paper's eq. (6) writes x_hat = cos(a) x + sin(a) y + dx, y_hat = -sin(a) x +
cos(a) y + dy, i.e. a rotation by -alpha. The PSO searches the paper's alpha; every result is
reported in the project's convention ``p_to = R(yaw) p_from + (x, y)`` (``shared.geometry.SE2``),
so ``yaw = -alpha`` and ``(x, y) = (dx, dy)``.

Pure: no clock, no I/O; randomness only from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from shared.geometry import SE2, fit_rigid_2d, wrap_angle

METHODS = ("pso", "closed", "ransac", "refine")


class AlignmentError(ValueError):
    """Two floors that cannot be aligned from their features (too few, degenerate)."""


@dataclass(frozen=True)
class PsoParams:
    """PSO settings. Bounds (9)-(11): alpha in [yaw_min, yaw_max), dx, dy within
    +-translation_bound_m.

    The paper bounds the translation by twice the map's size (``paper_translation_bound_m``).
    """

    n_particles: int = 100
    max_iterations: int = 400
    inertia: float = 0.729  # w, Clerc-Kennedy constriction values
    c_personal: float = 1.49445
    c_global: float = 1.49445
    translation_bound_m: float = 200.0
    alpha_min_rad: float = -math.pi
    alpha_max_rad: float = math.pi
    stall_iterations: int = 60  # stop when the best J improved by < stall_rel_tol for this long
    stall_rel_tol: float = 1e-10


@dataclass(frozen=True)
class RansacParams:
    inlier_m: float = 0.5  # a feature farther than this from its counterpart is an outlier
    max_hypotheses: int = 300  # all 2-point pairs are tried when there are at most this many
    min_pair_separation_m: float = 0.3
    refit_rounds: int = 3


@dataclass
class AlignResult:
    """A transform ``src floor -> dst floor`` in the project convention, with its residuals."""

    transform: SE2
    method: str
    cost_j: float  # eq. (7) over every feature [m^2]
    residuals_m: np.ndarray  # per feature |T(src_i) - dst_i|
    names: list[str]
    inliers: np.ndarray  # bool per feature (all True except for RANSAC)
    trace: np.ndarray = field(default_factory=lambda: np.zeros(0))  # PSO best J per iteration
    iterations: int = 0
    detail: dict = field(default_factory=dict)

    @property
    def rms_m(self) -> float:
        r = self.residuals_m[self.inliers] if self.inliers.any() else self.residuals_m
        return float(np.sqrt(np.mean(r**2))) if len(r) else 0.0

    def residuals_by_name(self) -> dict[str, float]:
        return {n: float(r) for n, r in zip(self.names, self.residuals_m, strict=True)}

    def outliers(self) -> list[str]:
        return [n for n, ok in zip(self.names, self.inliers, strict=True) if not ok]


# ---------------------------------------------------------------------------------------------
def cost_j(t: SE2, src: np.ndarray, dst: np.ndarray) -> float:
    """Equation (7) for a transform in the project convention."""
    return float(np.sum((t.apply(src) - dst) ** 2))


def paper_transform(alpha: float, dx: float, dy: float) -> SE2:
    """Eq. (6) parameters -> the project's SE2 (rotation by -alpha)."""
    return SE2(float(dx), float(dy), float(wrap_angle(-alpha)))


def cost_j_paper(params: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Eq. (7) for many (alpha, dx, dy) rows at once with eq. (6) as written; shape (P,)."""
    a, dx, dy = params[:, 0:1], params[:, 1:2], params[:, 2:3]
    c, s = np.cos(a), np.sin(a)
    xh = c * src[:, 0] + s * src[:, 1] + dx
    yh = -s * src[:, 0] + c * src[:, 1] + dy
    return np.sum((xh - dst[:, 0]) ** 2 + (yh - dst[:, 1]) ** 2, axis=1)


def paper_translation_bound_m(*extents_m: float) -> float:
    """Bounds (10)-(11): twice the largest map dimension [m] (the paper's +-2 lambda)."""
    return 2.0 * max(extents_m)


def _result(
    t: SE2,
    method: str,
    names: list[str],
    src: np.ndarray,
    dst: np.ndarray,
    inliers: np.ndarray | None = None,
    **kw,
) -> AlignResult:
    res = np.linalg.norm(t.apply(src) - dst, axis=1)
    mask = np.ones(len(src), bool) if inliers is None else inliers
    return AlignResult(t, method, cost_j(t, src, dst), res, list(names), mask, **kw)


def check_features(
    names: list[str], src: np.ndarray, dst: np.ndarray, src_floor: str = "?", dst_floor: str = "?"
) -> None:
    """Raise AlignmentError unless there are >= 2 common, distinct features."""
    if len(names) < 2:
        shown = ", ".join(names) if names else "none"
        raise AlignmentError(
            f"floors {src_floor!r} and {dst_floor!r} share {len(names)} feature(s) ({shown}); "
            "need >= 2 to align: add the same named features to both floors, an elevator that "
            "stops at both, or a known to_reference"
        )
    if np.max(np.linalg.norm(src - src[0], axis=1)) < 1e-6:
        raise AlignmentError(
            f"floors {src_floor!r} and {dst_floor!r}: the common features of {src_floor!r} all "
            "lie at one point; cannot fix the rotation"
        )


# ---------------------------------------------------------------------------------------------
def align_closed(names: list[str], src: np.ndarray, dst: np.ndarray) -> AlignResult:
    """Closed-form least squares (Kabsch / Umeyama without scale): the exact minimiser of J (7)."""
    return _result(fit_rigid_2d(src, dst), "closed", names, src, dst)


def align_pso(
    names: list[str],
    src: np.ndarray,
    dst: np.ndarray,
    rng: np.random.Generator,
    params: PsoParams = PsoParams(),
) -> AlignResult:
    """Particle swarm optimisation of J (7) over (alpha, dx, dy) within bounds (9)-(11), as the
    paper.

    Global-best PSO: v <- w v + c1 r1 (p_best - x) + c2 r2 (g_best - x); x <- x + v, with alpha
    wrapped into [alpha_min, alpha_max) when the full circle is allowed (constraint (9) is a
    circle; attractions then take the shorter way round) and clipped otherwise; translations are
    clipped to the box (10)-(11). Velocities are limited to half the box. Stops after
    ``max_iterations`` or when the best J stalls.
    """
    p = params
    lo = np.array([p.alpha_min_rad, -p.translation_bound_m, -p.translation_bound_m])
    hi = np.array([p.alpha_max_rad, p.translation_bound_m, p.translation_bound_m])
    span = hi - lo
    full_circle = span[0] >= 2 * math.pi - 1e-9
    vmax = 0.5 * span
    x = lo + rng.random((p.n_particles, 3)) * span
    v = (rng.random((p.n_particles, 3)) * 2 - 1) * vmax * 0.1
    f = cost_j_paper(x, src, dst)
    pbest, pbest_f = x.copy(), f.copy()
    g = int(np.argmin(f))
    gbest, gbest_f = x[g].copy(), float(f[g])
    trace = [gbest_f]
    last_improve = 0
    it = 0
    for it in range(1, p.max_iterations + 1):
        r1 = rng.random((p.n_particles, 3))
        r2 = rng.random((p.n_particles, 3))
        to_p, to_g = pbest - x, gbest - x
        if full_circle:  # the shorter way round the circle of constraint (9)
            to_p[:, 0] = wrap_angle(to_p[:, 0])
            to_g[:, 0] = wrap_angle(to_g[:, 0])
        v = p.inertia * v + p.c_personal * r1 * to_p + p.c_global * r2 * to_g
        np.clip(v, -vmax, vmax, out=v)
        x = x + v
        if full_circle:
            x[:, 0] = lo[0] + np.mod(x[:, 0] - lo[0], span[0])
            np.clip(x[:, 1:], lo[1:], hi[1:], out=x[:, 1:])
        else:
            np.clip(x, lo, hi, out=x)
        f = cost_j_paper(x, src, dst)
        better = f < pbest_f
        pbest[better] = x[better]
        pbest_f[better] = f[better]
        g = int(np.argmin(pbest_f))
        if pbest_f[g] < gbest_f * (1 - p.stall_rel_tol) - 1e-300:
            last_improve = it
        if pbest_f[g] < gbest_f:
            gbest, gbest_f = pbest[g].copy(), float(pbest_f[g])
        trace.append(gbest_f)
        if it - last_improve >= p.stall_iterations:
            break
    t = paper_transform(*gbest)
    return _result(
        t,
        "pso",
        names,
        src,
        dst,
        trace=np.array(trace),
        iterations=it,
        detail={"alpha_rad": float(gbest[0])},
    )


def _pair_hypotheses(
    src: np.ndarray, dst: np.ndarray, pairs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised exact 2-point fits: yaw and translation per pair (i, j)."""
    i, j = pairs[:, 0], pairs[:, 1]
    ds, dd = src[j] - src[i], dst[j] - dst[i]
    yaw = np.arctan2(dd[:, 1], dd[:, 0]) - np.arctan2(ds[:, 1], ds[:, 0])
    ms, md = (src[i] + src[j]) / 2, (dst[i] + dst[j]) / 2
    c, s = np.cos(yaw), np.sin(yaw)
    tx = md[:, 0] - (c * ms[:, 0] - s * ms[:, 1])
    ty = md[:, 1] - (s * ms[:, 0] + c * ms[:, 1])
    return yaw, tx, ty


def align_ransac(
    names: list[str],
    src: np.ndarray,
    dst: np.ndarray,
    rng: np.random.Generator,
    params: RansacParams = RansacParams(),
) -> AlignResult:
    """RANSAC over 2-point hypotheses, MSAC score, closed-form re-fits of every consensus set.

    Every pair is tried when there are few (deterministic); otherwise ``max_hypotheses`` random
    pairs from ``rng``. Pairs whose two distances disagree by more than 2 inlier thresholds, or
    whose points nearly coincide, are skipped. With fewer than 3 features no outlier can be
    told apart, and the result is the closed form. The largest re-fitted consensus set wins
    (ties: the lower MSAC cost).
    """
    n = len(src)
    if n < 3:
        r = align_closed(names, src, dst)
        r.method = "ransac"
        r.detail["note"] = "fewer than 3 features: no outlier can be detected"
        return r
    all_pairs = np.array(list(combinations(range(n), 2)))
    if len(all_pairs) > params.max_hypotheses:
        all_pairs = all_pairs[rng.choice(len(all_pairs), params.max_hypotheses, replace=False)]
    ls = np.linalg.norm(src[all_pairs[:, 1]] - src[all_pairs[:, 0]], axis=1)
    ld = np.linalg.norm(dst[all_pairs[:, 1]] - dst[all_pairs[:, 0]], axis=1)
    keep = (ls >= params.min_pair_separation_m) & (np.abs(ls - ld) <= 2 * params.inlier_m)
    pairs = all_pairs[keep] if keep.any() else all_pairs
    yaw, tx, ty = _pair_hypotheses(src, dst, pairs)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    px = c * src[:, 0] - s * src[:, 1] + tx[:, None] - dst[:, 0]
    py = s * src[:, 0] + c * src[:, 1] + ty[:, None] - dst[:, 1]
    e2 = px**2 + py**2  # (H, N)
    thr2 = params.inlier_m**2
    score = np.minimum(e2, thr2).sum(axis=1)  # MSAC: truncated quadratic loss
    # Local optimisation (Chum et al. 2003): re-fit every distinct consensus set in closed form
    # and re-score, so a good pair with slightly noisy partners still wins over a tight cluster.
    best_key: tuple[int, float] | None = None
    t, inl = SE2(), np.ones(n, bool)
    seen: set[bytes] = set()
    for h in np.argsort(score):
        cand = e2[h] < thr2
        if cand.sum() < 2 or cand.tobytes() in seen:
            continue
        seen.add(cand.tobytes())
        th = SE2(float(tx[h]), float(ty[h]), float(wrap_angle(yaw[h])))
        for _ in range(params.refit_rounds):
            th = fit_rigid_2d(src[cand], dst[cand])
            new = np.sum((th.apply(src) - dst) ** 2, axis=1) < thr2
            if new.sum() < 2 or np.array_equal(new, cand):
                break
            cand = new
        r2 = np.sum((th.apply(src) - dst) ** 2, axis=1)
        key = (-int(cand.sum()), float(np.minimum(r2, thr2).sum()))
        if best_key is None or key < best_key:
            best_key, t, inl = key, th, cand
    return _result(
        t,
        "ransac",
        names,
        src,
        dst,
        inliers=inl,
        iterations=len(pairs),
        detail={"hypotheses": int(len(pairs))},
    )
