"""Elevator monitor accuracy and speed: door (lidar, eqs. 1-5) and floor (barometer) over
simulated episodes.

Door: scripted scans (``sim_door``) of doors sliding open and shut, seen from outside (left of,
right of, facing) and inside the car, with people in front of the door, in the doorway and in
the car, lidar noise and dropouts. Scored per scan outside door transitions:

- ``door_accuracy``: share of scans classified right (each episode's first k-1 scans, the
  debounce warm-up of a monitor that has just seen the door, are not scored); ``unknown``
  counts as right only where a person truly hides >= 25 % of the door's rays, or the door is
  out of view
  (``door_accuracy_strict`` counts every ``unknown`` on a visible door as wrong);
- ``door_latency_scans``: scans from the first one with the door at least half open until the
  monitor says ``open`` (95th percentile over openings; ``_max`` too), openings hidden by a
  person excluded;
- ``false_open``: scans said ``open`` while the door was fully closed (any scenario);
- ``door_us_per_scan``: median time of one DoorMonitor.update (1081-ray scan).

Floor: simulated days (``sim_floor``) of rides of 1-9 floors with drift, HVAC transients,
intermediate (wrong-floor) stops and restarts in mid-ride; see ``sim_floor`` for the scoring.

World: both monitors against the hw_bridge in-process World (``sim_world``) on the real GDC
building and a generated 10-floor one: ``world_door_accuracy``, ``world_false_open``,
``world_door_latency_scans``, ``world_floor_accuracy`` over ``world_rides`` (and per building).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from services.elevator_monitor.bench.door_scenes import (
    ANGLE_INC,
    ANGLE_MIN,
    MOUNT,
    RANGE_MAX,
    RANGE_MIN,
    episodes,
)
from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.core_door import DoorMonitor
from shared.config import load_config

OCCLUDED_TRUTH = 0.25
GDC_BUILDING = (
    Path(__file__).resolve().parents[3] / "data" / "gdc" / "building.yaml"
)  # a person hiding at least this share of the door rays: unknown is right


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--door-episodes",
        type=int,
        default=300,
        help="door episodes (default 300, about 100 scans each)",
    )
    p.add_argument(
        "--floor-days",
        type=int,
        default=12,
        help="simulated days of rides (default 12, about 20 rides each)",
    )
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--config", help="elevator_monitor config YAML (default: built-in defaults)")
    p.add_argument(
        "--gamma-weighting", choices=("rays", "width"), help="override the config's gamma weighting"
    )
    p.add_argument(
        "--world-s",
        type=float,
        default=240.0,
        help="simulated seconds per building of the hw_bridge World set (default 240; 0: skip)",
    )
    p.add_argument(
        "--world-building",
        default=str(GDC_BUILDING),
        help="real building for the World set (default: the GDC building)",
    )


def run_door(cfg: MonitorConfig, n_episodes: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    eps = episodes(rng, n_episodes)
    scored = right = strict_right = false_open = unknown_visible = 0
    latencies: list[int] = []
    times: list[float] = []
    per_scenario: dict[str, list[int]] = {}
    for ep in eps:
        mon = DoorMonitor({"E": {"F": ep.door}}, cfg.door, cfg.debounce_scans)
        half_at: int | None = None
        opened_at: int | None = None
        hidden_opening = False
        sc = per_scenario.setdefault(ep.name, [0, 0])
        for i, s in enumerate(ep.scans):
            t0 = time.perf_counter()
            rep = mon.update(
                s.ranges, ANGLE_MIN, ANGLE_INC, RANGE_MIN, RANGE_MAX, MOUNT, ep.pose_est, "F", "E"
            )
            times.append(time.perf_counter() - t0)
            if s.label == "closed" and rep.state == "open":
                false_open += 1
            if half_at is None and s.opening >= 0.5 and s.label != "unknown":
                half_at = i
            if half_at is not None and opened_at is None and s.opening >= 0.5:
                hidden_opening |= s.occluded >= OCCLUDED_TRUTH
            if rep.state == "open" and opened_at is None and s.opening > 0:
                opened_at = i
            if s.label == "transition" or i < cfg.debounce_scans - 1:
                continue  # door moving, or the monitor's first k-1 scans (debounce warm-up)
            scored += 1
            ok_strict = rep.state == s.label
            ok = ok_strict or (rep.state == "unknown" and s.occluded >= OCCLUDED_TRUTH)
            if rep.state == "unknown" and s.label != "unknown":
                unknown_visible += 1
            right += ok
            strict_right += ok_strict
            sc[0] += ok
            sc[1] += 1
        if half_at is not None and not hidden_opening:
            latencies.append(
                max(0, (opened_at if opened_at is not None else len(ep.scans)) - half_at)
            )
    lat = np.array(latencies) if latencies else np.zeros(1)
    return {
        "door_accuracy": round(right / max(1, scored), 5),
        "door_accuracy_strict": round(strict_right / max(1, scored), 5),
        "door_latency_scans": float(np.percentile(lat, 95)),
        "door_latency_scans_max": int(lat.max()),
        "door_latency_scans_median": float(np.median(lat)),
        "false_open": false_open,
        "door_unknown_rate": round(unknown_visible / max(1, scored), 5),
        "door_us_per_scan": round(float(np.median(times)) * 1e6, 1),
        "door_us_per_scan_p95": round(float(np.percentile(times, 95)) * 1e6, 1),
        "door_episodes": len(eps),
        "door_scans_scored": scored,
        "door_openings_timed": len(latencies),
        "door_accuracy_by_scenario": {
            k: round(v[0] / max(1, v[1]), 4) for k, v in sorted(per_scenario.items())
        },
    }


def run(args: argparse.Namespace) -> dict:
    cfg = load_config(MonitorConfig, args.config)
    if args.gamma_weighting:
        cfg = replace(cfg, door=replace(cfg.door, gamma_weighting=args.gamma_weighting))
    print(f"door: {args.door_episodes} episodes ...", file=sys.stderr)
    out = {"gamma_weighting": cfg.door.gamma_weighting, "debounce_scans": cfg.debounce_scans}
    out.update(run_door(cfg, args.door_episodes, args.seed))
    try:
        from services.elevator_monitor.bench.floor_days import run_floor
    except ImportError:
        return out
    print(f"floor: {args.floor_days} days ...", file=sys.stderr)
    out.update(run_floor(cfg, args.floor_days, args.seed))
    if args.world_s > 0:
        from services.elevator_monitor.bench.world_runs import run_world_set

        out.update(run_world_set(cfg, args.seed, args.world_building, args.world_s))
    return out
