"""Navigation bench on GDC floor 3 in the simulator with people walking: AMCL, planner, TEB,
goal success, collisions and CPU.

The nav controller and the in-process simulator (``services.hw_bridge.core_world.World``) run in
one process on a simulated clock (``services.nav.bench.harness``), so no processes are needed:

* ``goal_success``: share of ``--goals`` random reachable goals (free cells with 0.7 m of map
  clearance, 4-15 m of path away, random yaw) reached within 30 s + 4x the path length at v_max;
  goals are driven one after another from wherever the robot is, with the sim's people walking.
* ``collisions``: the simulator's collision count of the robot's footprint over the whole run.
* ``amcl_rms_m`` / ``amcl_yaw_rms_deg``: nav's pose estimate against the sim's truth at every
  10 Hz control cycle while a goal is active (the in-sim drive, people occluding the lidar).
* ``plan_ms``: median of 3 plans between the two floor-3 locations farthest apart (graph build +
  Dijkstra + smoothing on the global costmap); ``plan_ms_drive_median``: replans while driving.
* ``teb_cycle_ms`` (median, and p90): one TEB optimisation; ``nav_step_ms``: one whole control
  cycle (localization, costmaps, planning when due, TEB).
* ``cpu_fraction``: nav's CPU time (process time inside its calls) per second of driving, i.e.
  its share of one core at real time.
* ``amcl_update_ms`` and the floor-switch numbers come from ``services.nav.bench.amcl``
  (1000 particles, 60 beams); its own route RMS is ``amcl_route_rms_m``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

from services.hw_bridge.core_world import World
from services.nav.bench import amcl as bench_amcl
from services.nav.bench.harness import NavSim
from services.nav.config import NavConfig
from services.nav.core_global_planner import PlanningError, plan
from shared.config import load_config

REPO = Path(__file__).resolve().parents[3]
DEFAULT_BUILDING = REPO / "data" / "gdc" / "building.yaml"
DEFAULT_SIM = REPO / "deploy" / "sim" / "default.yaml"
DEFAULT_CONFIG = REPO / "deploy" / "params" / "nav.yaml"


def _log(msg: str) -> None:
    print(f"[bench nav] {msg}", file=sys.stderr, flush=True)


def longest_plan_ms(ns: NavSim, repeats: int = 3) -> tuple[float, float, tuple[str, str]]:
    """(median ms, path length m, (from, to)) for the farthest-apart pair of locations that
    plans."""
    locs = ns.world.building.floor(ns.ctrl.floor_id).locations
    names = list(locs)
    pairs = sorted(
        (
            (math.dist(locs[a][:2], locs[b][:2]), a, b)
            for i, a in enumerate(names)
            for b in names[i + 1 :]
        ),
        reverse=True,
    )
    ns.ctrl.maps.global_cm.update(
        ns.ctrl.pose()
    )  # the costmap nav plans on (before its first update the
    cm = ns.ctrl.maps.global_cm.master  # master is all free, and a plan crossed unknown space)
    for _, a, b in pairs:
        try:
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                p = plan(cm, locs[a][:2], locs[b], ns.cfg.planner)
                times.append((time.perf_counter() - t0) * 1e3)
            return float(np.median(times)), p.length_m, (a, b)
        except PlanningError:
            continue
    return math.nan, 0.0, ("", "")


def random_goals(
    ns: NavSim, n: int, rng: np.random.Generator, clearance_m: float = 0.7
) -> np.ndarray:
    """Candidate goal cells: free with ``clearance_m`` from walls and unknown space."""
    m = ns.world.building.load_map(ns.ctrl.floor_id)
    free = m.grid == 0
    dist = ndimage.distance_transform_edt(free) * m.resolution_m
    rc = np.argwhere(dist >= clearance_m)
    pick = rc[rng.choice(len(rc), size=min(len(rc), 40 * n), replace=False)]
    xy = m.cell_to_world(pick)
    return np.column_stack([xy, rng.uniform(-math.pi, math.pi, len(xy))])


def run_bench(
    building: Path,
    sim: Path,
    config: Path,
    goals: int,
    seed: int,
    people: int,
    min_m: float = 4.0,
    max_m: float = 15.0,
) -> dict:
    cfg = load_config(NavConfig, config)
    world = World.from_files(building, sim, seed=seed, robot=None)
    world.add_robot("r1", "3:200")
    world.crowd.people.clear()
    world.spawn_people({"3": people, **{f: 0 for f in world.floors if f != "3"}})
    ns = NavSim(world, cfg, "r1", seed=seed)
    ns.start()
    _log(f"GDC floor 3, {len(world.crowd.people)} people walking; planning the longest plan")
    plan_ms, plan_len, pair = longest_plan_ms(ns)
    _log(f"  {plan_ms:.0f} ms for {plan_len:.1f} m ({pair[0]} -> {pair[1]})")
    rng = np.random.default_rng(seed + 100)
    cands = random_goals(ns, goals, rng)
    results, tried, wall0 = [], 0, time.perf_counter()
    for x, y, yaw in cands:
        if len(results) >= goals:
            break
        pose = ns.ctrl.pose()
        try:
            p = plan(ns.ctrl.maps.global_cm.master, pose[:2], (x, y, yaw), cfg.planner)
        except PlanningError:
            continue
        if not (min_m <= p.length_m <= max_m):
            continue
        tried += 1
        timeout = 30.0 + 4.0 * p.length_m / cfg.teb.v_max_mps
        t0 = world.t_s
        reply, state, reason = ns.goto(float(x), float(y), float(yaw), timeout, goal_id=f"g{tried}")
        ok = state == "succeeded"
        results.append(ok)
        for c in world.truth_robot("r1").collisions:
            if c.stamp_ns >= int(t0 * 1e9):
                _log(
                    f"    collision with {c.what} at ({c.x:.2f}, {c.y:.2f}), t = "
                    f"{c.stamp_ns / 1e9 - t0:.1f} s into the goal"
                )
        _log(
            f"  goal {len(results)}/{goals}: ({x:.1f}, {y:.1f}) {p.length_m:.1f} m: {state} in "
            f"{world.t_s - t0:.0f} s sim"
            f" {'' if ok else '(' + reason + ')'}; collisions so far {ns.collisions()}"
        )
        if not ok:
            ns.run_for(3.0, until_done=False, measure=False)  # let a failed goal settle
    s = ns.stats
    err = np.array(s.pose_err_m)
    yerr = np.array(s.yaw_err_rad)
    out = {
        "amcl_rms_m": round(float(np.sqrt(np.mean(err**2))), 4) if len(err) else None,
        "amcl_yaw_rms_deg": round(math.degrees(float(np.sqrt(np.mean(yerr**2)))), 3)
        if len(yerr)
        else None,
        "amcl_max_err_m": round(float(err.max()), 3) if len(err) else None,
        "plan_ms": round(plan_ms, 1),
        "plan_length_m": round(plan_len, 1),
        "plan_ms_drive_median": round(float(np.median(ns.ctrl.plan_ms)), 1)
        if ns.ctrl.plan_ms
        else None,
        "teb_cycle_ms": round(float(np.median(s.teb_ms)), 2) if s.teb_ms else None,
        "teb_cycle_ms_p90": round(float(np.percentile(s.teb_ms, 90)), 2) if s.teb_ms else None,
        "nav_step_ms": round(float(np.median(s.step_ms)), 2) if s.step_ms else None,
        "goal_success": round(sum(results) / len(results), 3) if results else 0.0,
        "goals": len(results),
        "collisions": ns.collisions(),
        "cpu_fraction": round(s.nav_cpu_s / s.driven_sim_s, 3) if s.driven_sim_s else None,
        "driven_sim_s": round(s.driven_sim_s, 1),
        "people": len(world.crowd.people),
        "bench_wall_s": round(time.perf_counter() - wall0, 1),
        "load_avg_1m": round(os.getloadavg()[0], 2),  # timings are only comparable at similar load
        "cpu_count": os.cpu_count(),
    }
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--building", default=str(DEFAULT_BUILDING), help="building.yaml (default: GDC)"
    )
    parser.add_argument(
        "--sim", default=str(DEFAULT_SIM), help="simulation file (default: deploy/sim/default.yaml)"
    )
    parser.add_argument(
        "--config", default=str(DEFAULT_CONFIG), help="nav params (default: deploy/params/nav.yaml)"
    )
    parser.add_argument(
        "--goals", type=int, default=20, help="random reachable goals to drive (default 20)"
    )
    parser.add_argument(
        "--people", type=int, default=6, help="people walking on floor 3 (default 6)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--quick", action="store_true", help="5 goals and the quick localization bench"
    )
    parser.add_argument("--skip-amcl", action="store_true", help="leave out bench_amcl's numbers")


def run(args: argparse.Namespace) -> dict:
    for p in (args.building, args.sim, args.config):
        if not Path(p).exists():
            from shared.cli import CliError

            raise CliError(f"{p} not found")
    goals = 5 if args.quick else args.goals
    out = run_bench(
        Path(args.building), Path(args.sim), Path(args.config), goals, args.seed, args.people
    )
    if not args.skip_amcl:
        _log("localization bench (services.nav.bench.amcl)")
        amcl = bench_amcl.run_all(args.building, args.seed, quick=args.quick)
        amcl["amcl_route_rms_m"] = amcl.pop("amcl_rms_m")
        amcl["amcl_route_yaw_rms_deg"] = amcl.pop("amcl_yaw_rms_deg")
        amcl.pop("amcl_max_err_m", None)
        out = {**out, **amcl}
    out["targets"] = {
        "amcl_rms_m": 0.10,
        "amcl_update_ms": 15,
        "plan_ms": 300,
        "teb_cycle_ms": 50,
        "goal_success": 0.95,
        "collisions": 0,
    }
    return out
