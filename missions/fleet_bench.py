"""Fleets of growing size on the same missions: how mission time and elevator waits grow with N.

For each N of ``--robots`` (default 1,2,3,4) one fleet demo (``missions.fleet``) with robots
r1..rN, each with the missions drawn from ``(seed, i)``: robot r1's missions are the same at
every N, so ``r1_mission_time_s`` compares like with like; ``mission_time_s_median`` is over
every robot's missions. Sim seconds. Prints per N: success rate, mission time per robot,
elevator wait (median, max), double boardings, robot collisions, min robot distance, RTF.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robots", default="1,2,3,4", help="fleet sizes, comma-separated (default 1,2,3,4)"
    )
    p.add_argument("--missions", type=int, default=3, help="missions per robot (default 3)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--floors", type=int, default=10, help="floors of the generated building (default 10)"
    )
    p.add_argument("--building", help="building.yaml (default: the generated office building)")
    p.add_argument("--people", type=int, default=4)
    p.add_argument("--rtf", default="auto", help="the simulator's real-time factor or auto")
    p.add_argument("--timeout-s", type=float, default=600.0, help="per mission, sim seconds")
    p.add_argument("--out-dir", default="runs/bench_fleet")


def run(args: argparse.Namespace) -> dict:
    from missions.fleet import run_fleet_demo
    from shared.cli import CliError

    try:
        sizes = [int(n) for n in args.robots.split(",") if n.strip()]
    except ValueError:
        raise CliError(f"--robots {args.robots!r}: give fleet sizes like 1,2,3,4") from None
    if not sizes or min(sizes) < 1:
        raise CliError("--robots: every fleet size must be at least 1")
    rows = []
    for n in sizes:
        print(f"[bench fleet] N = {n}", file=sys.stderr, flush=True)
        demo = argparse.Namespace(
            robots=n,
            missions=args.missions,
            seed=args.seed,
            floors=args.floors,
            building=args.building,
            people=args.people,
            rtf=args.rtf,
            camera=False,
            timeout_s=args.timeout_s,
            out=f"{args.out_dir}/n{n}",
        )
        rep = run_fleet_demo(demo)
        r1 = [
            r["duration_s"] for r in rep.get("runs", []) if r["robot"] == "r1" and r.get("success")
        ]
        rows.append(
            {
                "robots": n,
                **{
                    k: rep.get(k)
                    for k in (
                        "success_rate",
                        "missions",
                        "mission_time_s_median",
                        "mission_time_s_by_robot",
                        "elevator_wait_s",
                        "double_boardings",
                        "robot_collisions",
                        "min_robot_distance_m",
                        "rtf",
                        "map_mux_cpu_fraction",
                        "wall_s",
                    )
                },
                "r1_mission_time_s": round(sum(r1), 1) if len(r1) == args.missions else None,
            }
        )
    base = rows[0]
    for row in rows:
        if base["r1_mission_time_s"] and row["r1_mission_time_s"]:
            row["r1_time_vs_first"] = round(row["r1_mission_time_s"] / base["r1_mission_time_s"], 2)
        if base["mission_time_s_median"] and row["mission_time_s_median"]:
            row["median_time_vs_first"] = round(
                row["mission_time_s_median"] / base["mission_time_s_median"], 2
            )
    return {"missions_per_robot": args.missions, "seed": args.seed, "by_fleet_size": rows}
