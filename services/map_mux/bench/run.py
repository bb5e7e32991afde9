"""Floor alignment and map switching: closed form, PSO (as the paper), RANSAC, ICP refine,
switch latency.

Prints closed_ms (median time of the closed form on GDC 3 -> 2) and closed_gap (its J over the
best J found by PSO and Nelder-Mead restarts, minus 1: <= 0 means it is the optimum); pso_ms and
pso_gap (J_pso / J_optimal - 1 at the end of each run, the worst of the runs), on the real GDC
features and on randomly moved copies; ransac_ok (share of trials with one feature corrupted by
1.5-10 m where RANSAC flags exactly that feature and matches the fit without it; 12 features:
GDC floor 2's elevator corners and 6 spread wall cells, moved by a random transform, 0.1 m noise;
ransac_ok_gdc6: the same on the 6 real GDC 3 -> 2 pairs, where a few trials are unidentifiable);
refine_err_cells / refine_err_deg (worst of 30 trials: GDC floor 2 moved into a new frame by a
random rigid transform, features perturbed by N(0, 0.2 m) per axis, closed-form seed, then ICP;
translation error at the walls' centroid, in cells); switch_p99_ms (see bench_switch).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from services.map_mux.core_align import (
    PsoParams,
    align_closed,
    align_pso,
    align_ransac,
    cost_j,
    paper_translation_bound_m,
)
from services.map_mux.core_refine import WallModel, move_map, occupied_points, refine_icp
from shared.building import load_building
from shared.geometry import SE2, wrap_angle

DEFAULT_BUILDING = Path(__file__).resolve().parents[3] / "data" / "gdc" / "building.yaml"


def add_arguments(p) -> None:
    p.add_argument("--building", default=str(DEFAULT_BUILDING), help="the real building (GDC)")
    p.add_argument("--trials", type=int, default=30, help="refinement trials")
    p.add_argument("--ransac-trials", type=int, default=200)
    p.add_argument("--pso-runs", type=int, default=10, help="PSO runs per feature set")
    p.add_argument("--switches", type=int, default=200, help="floor switches timed")
    p.add_argument("--robots", type=int, default=10)
    p.add_argument("--floors", type=int, default=10)
    p.add_argument("--no-switch", action="store_true", help="skip the process-level switch bench")
    p.add_argument("--seed", type=int, default=0)


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _random_se2(rng: np.random.Generator, trans_m: float = 20.0) -> SE2:
    return SE2(
        float(rng.uniform(-trans_m, trans_m)),
        float(rng.uniform(-trans_m, trans_m)),
        float(rng.uniform(-math.pi, math.pi)),
    )


def _optimum_by_search(
    src: np.ndarray, dst: np.ndarray, rng: np.random.Generator, starts: int = 20
) -> float:
    """Best J of Nelder-Mead from many random starts: an independent check of the closed form."""
    f = lambda p: cost_j(SE2(p[0], p[1], p[2]), src, dst)  # noqa: E731
    best = math.inf
    for _ in range(starts):
        x0 = [rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-math.pi, math.pi)]
        r = minimize(
            f,
            x0,
            method="Nelder-Mead",
            options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000, "maxfev": 40000},
        )
        best = min(best, float(r.fun))
    return best


def bench_features(b, rng: np.random.Generator, pso_runs: int, ransac_trials: int) -> dict:
    names, src, dst = b.common_features("3", "2")
    maps = [b.load_map(f) for f in ("2", "3")]
    bound = paper_translation_bound_m(
        *[v for m in maps for v in (m.width * m.resolution_m, m.height * m.resolution_m)]
    )
    # closed form: time and optimality
    reps = 2000
    t0 = time.perf_counter()
    for _ in range(reps):
        closed = align_closed(names, src, dst)
    closed_ms = (time.perf_counter() - t0) / reps * 1e3
    sets = [(src, dst)]
    for _ in range(3):  # randomly moved copies: the optimum is far from the identity
        t = _random_se2(rng, 100.0)
        sets.append((src, t.apply(dst)))
    pso_ms, pso_gaps, closed_gaps, iters = [], [], [], []
    for s, d in sets:
        jc = align_closed(names, s, d).cost_j
        best_other = _optimum_by_search(s, d, rng)
        for _ in range(pso_runs):
            t0 = time.perf_counter()
            r = align_pso(names, s, d, rng, PsoParams(translation_bound_m=bound))
            pso_ms.append((time.perf_counter() - t0) * 1e3)
            pso_gaps.append(r.cost_j / jc - 1)
            iters.append(r.iterations)
            best_other = min(best_other, r.cost_j)
        closed_gaps.append(jc / best_other - 1)
    _say(
        f"closed {closed_ms:.3f} ms; PSO median {np.median(pso_ms):.1f} ms, worst gap "
        f"{max(pso_gaps):.2e}"
    )
    # RANSAC: one corrupted feature. (a) the real GDC 3 -> 2 pairs (6, four of them within 5 m of
    # each other: a far corner moved along the arc round that cluster is unidentifiable);
    # (b) floor 2's elevator corners plus 6 spread wall cells, moved by a random transform.
    ok_gdc = _ransac_trials(names, src, dst, rng, ransac_trials, 0.0)
    fm = maps[0]
    walls = occupied_points(fm)
    extra = _spread(walls, 6, rng)
    feats = b.features("2")
    fnames = sorted(feats) + [f"wall{i}" for i in range(len(extra))]
    fpts = np.vstack([np.array([feats[nm] for nm in sorted(feats)]), extra])
    ok = _ransac_trials(fnames, fpts, fpts, rng, ransac_trials, 0.1)
    return {
        "closed_ms": closed_ms,
        "closed_gap": max(closed_gaps),
        "closed_j_m2": closed.cost_j,
        "pso_ms": float(np.median(pso_ms)),
        "pso_ms_max": float(max(pso_ms)),
        "pso_gap": float(max(pso_gaps)),
        "pso_iterations_median": float(np.median(iters)),
        "pso_translation_bound_m": bound,
        "ransac_ok": ok,
        "ransac_ok_gdc6": ok_gdc,
        "ransac_trials": ransac_trials,
    }


def _spread(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k points far apart (farthest-point sampling from a random start)."""
    out = [points[int(rng.integers(len(points)))]]
    d = np.linalg.norm(points - out[0], axis=1)
    for _ in range(k - 1):
        out.append(points[int(np.argmax(d))])
        d = np.minimum(d, np.linalg.norm(points - out[-1], axis=1))
    return np.array(out)


def _ransac_trials(
    names: list[str],
    src: np.ndarray,
    dst: np.ndarray,
    rng: np.random.Generator,
    trials: int,
    noise_m: float,
) -> float:
    """Share of trials where RANSAC flags exactly the corrupted feature and matches the fit without
    it."""
    ok = 0
    c = src.mean(axis=0)
    for _ in range(trials):
        t = _random_se2(rng, 100.0)
        d = t.apply(dst) + rng.normal(0.0, noise_m, dst.shape)
        k = int(rng.integers(len(names)))
        good = np.arange(len(names)) != k
        ref = align_closed(
            [nm for i, nm in enumerate(names) if good[i]], src[good], d[good]
        ).transform
        ang, mag = rng.uniform(0, 2 * math.pi), rng.uniform(1.5, 10.0)
        d[k] += mag * np.array([math.cos(ang), math.sin(ang)])
        r = align_ransac(names, src, d, rng)
        same = np.linalg.norm(r.transform.apply(c) - ref.apply(c)) < 0.05 and abs(
            wrap_angle(r.transform.yaw - ref.yaw)
        ) < math.radians(0.1)
        ok += int(r.outliers() == [names[k]] and same)
    return ok / trials


def bench_refine(
    b, rng: np.random.Generator, trials: int, floor_id: str = "2", sigma_m: float = 0.2
) -> dict:
    fm = b.load_map(floor_id)
    feats = b.features(floor_id)
    names = sorted(feats)
    fa = np.array([feats[n] for n in names])
    pts = occupied_points(fm)
    cen = pts.mean(axis=0)
    errs, degs, seed_errs, seed_degs, ms = [], [], [], [], []
    for _ in range(trials):
        t_true = _random_se2(rng)
        moved = move_map(fm, t_true)
        fb = t_true.apply(fa) + rng.normal(0.0, sigma_m, fa.shape)
        seed = align_closed(names, fa, fb).transform
        t0 = time.perf_counter()
        r = refine_icp(pts, WallModel(occupied_points(moved)), seed)
        ms.append((time.perf_counter() - t0) * 1e3)
        for t, e, d in ((r.transform, errs, degs), (seed, seed_errs, seed_degs)):
            e.append(float(np.linalg.norm(t.apply(cen) - t_true.apply(cen)) / fm.resolution_m))
            d.append(abs(math.degrees(wrap_angle(t.yaw - t_true.yaw))))
    _say(
        f"refine: worst {max(errs):.3f} cells / {max(degs):.4f} deg over {trials} trials (seed "
        f"worst {max(seed_errs):.2f} cells / {max(seed_degs):.3f} deg)"
    )
    return {
        "refine_err_cells": max(errs),
        "refine_err_deg": max(degs),
        "refine_err_cells_median": float(np.median(errs)),
        "refine_err_deg_median": float(np.median(degs)),
        "refine_seed_err_cells_median": float(np.median(seed_errs)),
        "refine_seed_err_deg_median": float(np.median(seed_degs)),
        "refine_ms": float(np.median(ms)),
        "refine_trials": trials,
    }


def run(args) -> dict:
    rng = np.random.default_rng(args.seed)
    b = load_building(args.building)
    out = {"building": b.name}
    out.update(bench_features(b, rng, args.pso_runs, args.ransac_trials))
    out.update(bench_refine(b, rng, args.trials))
    if not args.no_switch:
        from services.map_mux.bench.switch import run_switch_bench

        out.update(
            run_switch_bench(
                Path(args.building),
                args.robots,
                args.floors,
                args.switches,
                seed=args.seed,
                progress=_say,
            )
        )
    out["targets"] = {
        "closed_ms<=1": out["closed_ms"] <= 1.0,
        "closed_optimal": out["closed_gap"] <= 1e-9,
        "pso_gap<=0.01": out["pso_gap"] <= 0.01,
        "pso_ms<=500": out["pso_ms_max"] <= 500,
        "ransac_ok=1": out["ransac_ok"] == 1.0,
        "refine_err_cells<=0.5": out["refine_err_cells"] <= 0.5,
        "refine_err_deg<=0.2": out["refine_err_deg"] <= 0.2,
    }
    if "switch_p99_ms" in out:
        out["targets"]["switch_p99_ms<=50"] = out["switch_p99_ms"] <= 50
    return out
