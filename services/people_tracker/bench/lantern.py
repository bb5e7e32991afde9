"""Hall-lantern reader against the simulator's truth (``liftnav bench lantern --json``).

Generates the 3-floor office building (``generate_building``, seed ``--office-seed``) and runs
the hw_bridge World in-process on its middle floor, where cars leave both up and down. The robot
stands in the hallway in front of the two elevators at ``--runs`` places (3.3-6.6 m from the door
line, in front of either door or between them, facing the doors, no wall between it and either
lantern; ``distances_m``), with people walking about; every
``--call-every-s`` each car is sent to this floor by a hall call up or down or a car call (the
lantern then shows up, down or, with nowhere to go next, nothing), and the crowd calls cars too.
Camera frames (``--camera-hz``, the reader's rate in the node) go through
``core_lantern.read_frame`` with the robot pose a localizer would give (the truth plus a fixed
error per run, ``--pose-noise-m`` / ``--pose-noise-rad`` standard deviations), and each reading
is compared with the truth of the same instant (``ElevatorTruth.lantern`` / ``lantern_floor_id``):

- ``arrivals`` (a car standing at the floor with its door not closed), ``arrivals_in_view`` (the
  reader reported that elevator in at least one frame of the arrival) and
  ``arrivals_read_correctly``: the fraction of arrivals in view whose every reading was right
  (target >= 0.98).
- ``frame_accuracy``: readings equal to the truth, of all readings (lit and unlit).
- ``false_lit_while_unlit``: readings of "up"/"down" while that lantern was unlit, and
  ``false_lit_rate`` of all readings of unlit lanterns; ``missed_lit``: "none" while lit.
- ``reader_ms_median`` / ``reader_cpu_ms_mean``: one frame through the reader (JPEG decode
  included; all elevators of the floor), wall and CPU time.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from services.people_tracker.core_lantern import LanternParams, floor_doors, read_frame
from shared.geometry import SE2

ROBOT = "r1"
SHOW = {1: "up", -1: "down", 0: "none"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=6, help="robot places (and seeds), 1-8")
    p.add_argument("--duration-s", type=float, default=75.0, help="simulated seconds per run")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--office-seed", type=int, default=1, help="seed of the generated building")
    p.add_argument("--camera-hz", type=float, default=5.0, help="frames read per second")
    p.add_argument("--call-every-s", type=float, default=12.0, help="seconds between car calls")
    p.add_argument("--people", type=int, default=4, help="people walking on the robot's floor")
    p.add_argument("--pose-noise-m", type=float, default=0.04, help="localizer error std [m]")
    p.add_argument("--pose-noise-rad", type=float, default=0.012, help="heading error std [rad]")


def _log(msg: str) -> None:
    print(f"[bench lantern] {msg}", file=sys.stderr, flush=True)


def _places(world, fid: str) -> list[tuple[float, float, float]]:
    """Up to 8 robot poses 3.3-6.6 m in front of the floor's doors (in front of either door or
    between them), facing the doors, from which no wall hides a lantern; nearest first."""
    doors = [d for _, d in floor_doors(world.building, fid)]
    a, b = doors[0], doors[-1]
    nx, ny = a.inward_normal
    mid = ((a.center[0] + b.center[0]) / 2, (a.center[1] + b.center[1]) / 2)
    floor = world.floors[fid]
    clear = []
    for d in (3.3, 3.8, 4.3, 4.8, 5.4, 6.0, 6.6):
        for cx, cy in (a.center, mid, b.center):
            x, y = cx - nx * d, cy - ny * d
            sight = [
                np.linspace((x, y), (dd.lantern_xyz[0], dd.lantern_xyz[1]), 80)[:-4] for dd in doors
            ]
            if not floor.is_blocked(np.concatenate(sight)).any():
                clear.append((x, y, math.atan2(mid[1] - y, mid[0] - x)))
    pick = np.unique(np.rint(np.linspace(0, len(clear) - 1, min(8, len(clear)))).astype(int))
    return [clear[i] for i in pick]


def _call(world, fid: str, rng: np.random.Generator) -> None:
    """Send every car of the floor here: a hall call up or down, or a car call (no way onwards)."""
    for eid, car in world.cars.items():
        if fid not in car.heights or (car.at_floor == fid and car.phase != "closed"):
            continue
        k = int(rng.integers(3))
        if k == 2:
            world.press_car(eid, fid)
        else:
            world.press_hall(eid, fid, (1, -1)[k])


def _run_one(args, bpath: Path, run: int, params: LanternParams) -> dict:
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_config import SimConfig
    from shared.building import load_building

    b = load_building(bpath)
    fid = b.floor_ids_by_level()[len(b.floors) // 2]
    base = SimConfig()
    sim = replace(base, seed=args.seed + run, people=replace(base.people, per_floor=1))
    rng = np.random.default_rng(args.seed + run)
    world = World(b, sim, rng)
    places = _places(world, fid)
    x, y, yaw = places[run % len(places)]
    world.add_robot(ROBOT, pose=(fid, x, y, yaw))
    world.spawn_people({fid: args.people})
    err_rng = np.random.default_rng(20_000 + args.seed + run)
    err = err_rng.normal(0.0, [args.pose_noise_m, args.pose_noise_m, args.pose_noise_rad])
    believed = SE2(x + err[0], y + err[1], yaw + err[2])
    doors = floor_doors(b, fid)
    n = doors[0][1].inward_normal
    dt, t0 = 0.05, world.t_s
    next_frame, next_call = t0, t0
    stats = {"readings": [], "wall_ms": [], "cpu_ms": [], "arrivals": {}}
    arrival_no = {eid: 0 for eid, _ in doors}
    while world.t_s - t0 < args.duration_s:
        if world.t_s >= next_call - 1e-9:
            next_call += args.call_every_s
            _call(world, fid, rng)
        st = world.robot_state(ROBOT)
        world.step(dt)
        st.x, st.y, st.yaw, st.v, st.w = x, y, yaw, 0.0, 0.0  # the robot stands
        for eid, _ in doors:  # a new arrival each time a car's door leaves "closed" here
            car = world.cars[eid]
            here = car.at_floor == fid and car.phase != "closed"
            key = (run, eid, arrival_no[eid])
            if here:
                stats["arrivals"].setdefault(key, [])
            elif key in stats["arrivals"]:
                arrival_no[eid] += 1
        if world.t_s < next_frame - 1e-9:
            continue
        next_frame += 1.0 / args.camera_hz
        frame = world.rgbd(ROBOT)
        w0, c0 = time.perf_counter(), time.process_time()
        readings = read_frame(frame, believed, doors, params)
        stats["wall_ms"].append((time.perf_counter() - w0) * 1e3)
        stats["cpu_ms"].append((time.process_time() - c0) * 1e3)
        for r in readings:
            truth = world.truth_elevator(r.elevator_id)
            shown = SHOW[truth.lantern] if truth.lantern_floor_id == fid else "none"
            stats["readings"].append((r.direction, shown, r.confidence))
            key = (run, r.elevator_id, arrival_no[r.elevator_id])
            if key in stats["arrivals"]:
                stats["arrivals"][key].append(r.direction == shown)
    d_m = abs((x - doors[0][1].center[0]) * n[0] + (y - doors[0][1].center[1]) * n[1])
    _log(f"run {run + 1}: robot at {x:.2f}, {y:.2f} ({d_m:.1f} m from the door line), "
         f"{len(stats['wall_ms'])} frames, {len(stats['readings'])} readings, "
         f"{len(stats['arrivals'])} arrivals")  # fmt: skip
    stats["distance_m"] = d_m
    return stats


def run(args: argparse.Namespace) -> dict:
    import cv2

    from services.hw_bridge.generator import generate_building

    cv2.setNumThreads(1)  # the reader's CPU time, not a thread pool's
    params = LanternParams()
    if not 1 <= args.runs <= 8:
        raise SystemExit("liftnav bench lantern: --runs must be 1 .. 8")
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="liftnav-bench-lantern-") as tmp:
        bpath = generate_building(Path(tmp) / "building", floors=3, seed=args.office_seed)
        _log(f"generated the 3-floor office building (seed {args.office_seed})")
        parts = [_run_one(args, bpath, k, params) for k in range(args.runs)]
    readings = [r for p in parts for r in p["readings"]]
    arrivals = {k: v for p in parts for k, v in p["arrivals"].items()}
    in_view = [v for v in arrivals.values() if v]
    unlit = [r for r in readings if r[1] == "none"]
    lit = [r for r in readings if r[1] != "none"]
    wall = [m for p in parts for m in p["wall_ms"]]
    cpu = [m for p in parts for m in p["cpu_ms"]]
    correct = sum(all(v) for v in in_view)
    return {
        "runs": args.runs,
        "simulated_s": args.runs * args.duration_s,
        "distances_m": [round(p["distance_m"], 1) for p in parts],
        "frames": len(wall),
        "readings": len(readings),
        "arrivals": len(arrivals),
        "arrivals_in_view": len(in_view),
        "arrivals_read_correctly": round(correct / len(in_view), 4) if in_view else None,
        "frame_accuracy": round(sum(a == b for a, b, _ in readings) / max(len(readings), 1), 4),
        "lit_readings": len(lit),
        "missed_lit": sum(a == "none" for a, _, _ in lit),
        "wrong_direction": sum(a not in ("none", b) for a, b, _ in lit),
        "false_lit_while_unlit": sum(a != "none" for a, _, _ in unlit),
        "false_lit_rate": round(sum(a != "none" for a, _, _ in unlit) / max(len(unlit), 1), 4),
        "confidence_median": round(float(np.median([c for *_, c in readings])), 3)
        if readings
        else None,
        "reader_ms_median": round(float(np.median(wall)), 2) if wall else None,
        "reader_cpu_ms_mean": round(float(np.mean(cpu)), 2) if cpu else None,
        "bench_wall_s": round(time.perf_counter() - t_start, 1),
        "targets": {"arrivals_read_correctly": ">= 0.98"},
    }
