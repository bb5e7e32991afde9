"""Missions end to end: N full demos (each service a process), random seeds, floors, places, people.

Prints success share, durations, distances to people, collisions and CPU by service. Default:
the generated 10-floor building, random start and goal floors and offices per run; with
``--building`` and ``--start``/``--to`` (e.g. GDC 2 -> 3) the same mission with other seeds.
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np

from shared.building import load_building


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=20, help="missions (default 20)")
    p.add_argument("--seed", type=int, default=100, help="first seed (default 100)")
    p.add_argument(
        "--building", help="building.yaml (default: the generated 10-floor building, new per seed)"
    )
    p.add_argument("--start", help="FLOOR:LOCATION for every run (default: random office)")
    p.add_argument(
        "--to", help="FLOOR:LOCATION for every run (default: random office on another floor)"
    )
    p.add_argument("--people", type=int, default=4, help="people per floor (default 4)")
    p.add_argument("--no-camera", action="store_true", help="lidar-only people tracking")
    p.add_argument(
        "--timeout-s",
        type=float,
        default=420.0,
        help="per-mission timeout, mission (sim) seconds (default 420)",
    )
    p.add_argument(
        "--out-dir", default="runs/bench_mission", help="where each run's log, PNGs and report go"
    )
    p.add_argument(
        "--stress",
        type=int,
        default=0,
        metavar="N",
        help="N busy-loop processes beside the system for every run (1 = one core taken)",
    )
    p.add_argument(
        "--secure",
        action="store_true",
        help="credentials per service and access rules on the bus (shared.security)",
    )


def _random_mission(building_path, rng: np.random.Generator) -> tuple[str, str]:
    b = load_building(building_path)
    floors = b.floor_ids_by_level()
    a, c = rng.choice(len(floors), size=2, replace=False)

    def office(fid: str) -> str:
        names = sorted(n for n in b.floors[fid].locations if n.startswith("office_")) or sorted(
            b.floors[fid].locations
        )
        return f"{fid}:{names[int(rng.integers(len(names)))]}"

    return office(floors[a]), office(floors[c])


def run(args: argparse.Namespace) -> dict:
    from missions.demo import run_demo
    from services.hw_bridge.generator import generate_building

    results = []
    for i in range(args.runs):
        seed = args.seed + i
        out = f"{args.out_dir}/run_{seed}"
        rng = np.random.default_rng(seed)
        building = args.building
        if building is None:
            building = str(generate_building(f"{out}/building", floors=10, seed=seed))
        start, to = args.start, args.to
        if not (start and to):
            rs, rt = _random_mission(building, rng)
            start, to = start or rs, to or rt
        demo_args = argparse.Namespace(
            building=building,
            start=start,
            to=to,
            seed=seed,
            floors=10,
            people=args.people,
            out=out,
            timeout_s=args.timeout_s,
            no_camera=args.no_camera,
            stress=args.stress,
            secure=args.secure,
        )
        print(
            f"[bench mission] run {i + 1}/{args.runs}: seed {seed} {start} -> {to}",
            file=sys.stderr,
            flush=True,
        )
        try:
            rep = run_demo(demo_args)
        except Exception as exc:  # noqa: BLE001 - one broken run is a failed mission, not a dead bench
            rep = {"success": False, "last_error": f"{type(exc).__name__}: {exc}"}
        stuck = rep.get("stuck_in") or {}
        cause = (
            ""
            if rep.get("success")
            else f": {rep.get('last_error', '')} "
            f"(in {stuck.get('state')} for {stuck.get('for_s')} s)"
        )
        print(
            f"[bench mission]   -> {'ok' if rep.get('success') else 'FAILED'} "
            f"in {rep.get('duration_s', 0)} s{cause}",
            file=sys.stderr,
            flush=True,
        )
        results.append(
            {
                "seed": seed,
                "start": start,
                "to": to,
                "log_dir": out,
                **{k: rep.get(k) for k in RUN_FIELDS},
            }
        )
    return summary(results, args.stress)


RUN_FIELDS = (
    "success",
    "outcome",
    "duration_s",
    "phase_durations_s",
    "rides",
    "recalls",
    "collisions",
    "min_person_distance_m",
    "final_error_m",
    "cpu_total",
    "cpu_by_service",
    "wall_s",
    "stress",
    "last_error",
    "stuck_in",
)


def summary(results: list[dict], stress: int) -> dict:
    """Overall figures of a list of runs (each a RUN_FIELDS dict)."""
    ok = [r for r in results if r["success"]]
    dists = [r["min_person_distance_m"] for r in results if r["min_person_distance_m"] is not None]
    cpus = [r["cpu_total"] for r in results if r["cpu_total"] is not None]
    return {
        "missions": len(results),
        "succeeded": len(ok),
        "success_rate": round(len(ok) / max(len(results), 1), 3),
        "duration_s_median": round(statistics.median(r["duration_s"] for r in ok), 1)
        if ok
        else None,
        "wall_s_median": round(statistics.median(r["wall_s"] for r in results if r["wall_s"]), 1)
        if results
        else None,
        "collisions": sum(r["collisions"] or 0 for r in results),
        "min_person_distance_m": min(dists) if dists else None,
        "cpu_total_median": round(statistics.median(cpus), 3) if cpus else None,
        "cpu_total_max": round(max(cpus), 3) if cpus else None,
        "cpu_by_service_median": _median_by_key(
            [r["cpu_by_service"] for r in results if r.get("cpu_by_service")]
        ),
        "phase_durations_s_median": _median_by_key(
            [r["phase_durations_s"] for r in ok if r.get("phase_durations_s")]
        ),
        "stress": stress,
        "failures": [
            {
                "seed": r["seed"],
                "cause": r["last_error"],
                "stuck_in": r["stuck_in"],
                "log_dir": r["log_dir"],
            }
            for r in results
            if not r["success"]
        ],
        "runs": results,
    }


def _median_by_key(rows: list[dict]) -> dict:
    keys_ = sorted({k for r in rows for k in r})
    return {k: round(statistics.median(r[k] for r in rows if k in r), 3) for k in keys_}
