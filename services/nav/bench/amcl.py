"""Localization benchmarks on the real GDC maps: AMCL update time, tracking accuracy while
driving, and relocalisation after a floor switch.

* ``amcl_update_ms``: median time of one filter update (motion + 60-beam likelihood field +
  KLD resampling + cluster estimate) with the particle count pinned to 1000, measured on scans
  of a drive through GDC floor 3.
* ``amcl_rms_m`` / ``amcl_yaw_rms_deg``: RMS error of the published estimate (carried forward by
  odometry between filter updates, as AMCL's map->odom does) against truth at every 10 Hz scan of
  a ~120 m drive through floor 3, after a ``warmup_m`` of driving from an initial pose given
  0.3 m / 0.1 rad off; default (KLD 500-3000) configuration.
* ``floor_switch_reloc_m``: after a ride between floors 2 and 3 in each elevator, the distance
  driven out of the car until the estimate stays within 0.10 m and 3 deg of truth (max over
  trials; 0 when it already is when the map arrives); by the door method (default) and, for
  comparison, by the building transforms.

The world is ``core_localization_sim`` (scans ray cast on the floor map with noise, clutter and
drop-outs, drifting odometry); truth on the new floor is the pose relative to the car preserved,
perturbed by a door-annotation error of 5 cm / 0.02 rad. Run alone:
``python -m services.nav.bench.amcl [--building FILE] [--seed N] [--quick]`` prints JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from services.nav.bench.localization_sim import (
    DriftingOdometry,
    ScanSimulator,
    drive_route,
    plan_route,
)
from services.nav.core_amcl import Amcl, AmclParams
from services.nav.core_floor_switch import (
    CarriedPose,
    carry_by_door,
    carry_pose_detailed,
    pose_error,
    relocalize,
)
from shared.building import Building, load_building

DEFAULT_BUILDING = Path(__file__).resolve().parents[3] / "data" / "gdc" / "building.yaml"
TRACK_ROUTE = ("200", "500", "414b", "436", "418", "300")  # floor 3 locations
RELOC_POS_M = 0.10
RELOC_YAW_RAD = math.radians(3.0)


def _log(msg: str) -> None:
    print(f"[bench_amcl] {msg}", file=sys.stderr, flush=True)


def _sim_drive(
    amcl: Amcl,
    sim: ScanSimulator,
    truth: np.ndarray,
    rng: np.random.Generator,
    start_odom=(0.0, 0.0, 0.0),
):
    """Drive the filter along true poses; yields per step (driven_m, est, truth, updated,
    update_s)."""
    odom = DriftingOdometry(start_xyyaw=start_odom)
    driven = 0.0
    prev = truth[0]
    mount = sim.lidar.mount_xyyaw
    for k, p in enumerate(truth):
        if k:
            d = math.hypot(p[0] - prev[0], p[1] - prev[1])
            driven += d
            odom.step(d, float((p[2] - prev[2] + math.pi) % (2 * math.pi) - math.pi), rng)
        prev = p
        ranges, angles = sim.scan((float(p[0]), float(p[1]), float(p[2])), rng)
        t0 = time.perf_counter()
        updated = amcl.update(odom.pose, ranges, angles, mount, sim.lidar.range_max_m)
        dt = time.perf_counter() - t0
        if updated:
            t1 = time.perf_counter()
            amcl.estimate()
            dt += time.perf_counter() - t1
        yield driven, amcl.estimate()[0], p, updated, dt


def bench_tracking(
    building: Building,
    floor_id: str = "3",
    seed: int = 0,
    config: AmclParams | None = None,
    warmup_m: float = 2.0,
    max_route_m: float | None = None,
) -> dict:
    """Tracking accuracy and update time along ``TRACK_ROUTE`` on one floor."""
    config = config or AmclParams()
    fmap = building.load_map(floor_id)
    locs = building.floor(floor_id).locations
    rng = np.random.default_rng(seed)
    route = plan_route(
        fmap.grid,
        fmap.resolution_m,
        fmap.origin[:2],
        [locs[n][:2] for n in TRACK_ROUTE],
        clearance_m=0.3,
    )
    truth = drive_route(route, locs[TRACK_ROUTE[0]][2])
    if max_route_m is not None:
        seg = np.hypot(*np.diff(truth[:, :2], axis=0).T)
        truth = truth[: int(np.searchsorted(np.cumsum(seg), max_route_m)) + 1]
    sim = ScanSimulator(fmap.grid, fmap.resolution_m, fmap.origin[:2])
    amcl = Amcl(config, rng)
    amcl.set_map(fmap.grid, fmap.resolution_m, fmap.origin[:2], floor_id)
    x, y, yaw = truth[0]
    amcl.initialize((x + 0.3, y - 0.1, yaw + 0.1), np.diag([0.3**2, 0.3**2, 0.15**2]))
    errs, yerrs, times, counts, driven = [], [], [], [], 0.0
    for driven, est, p, updated, dt in _sim_drive(amcl, sim, truth, rng):
        if updated:
            times.append(dt)
            counts.append(len(amcl.poses))
        if driven >= warmup_m:
            e, ye = pose_error(est, p)
            errs.append(e)
            yerrs.append(ye)
    errs_a, yerrs_a = np.array(errs), np.array(yerrs)
    return {
        "rms_m": float(np.sqrt(np.mean(errs_a**2))),
        "yaw_rms_deg": math.degrees(float(np.sqrt(np.mean(yerrs_a**2)))),
        "max_err_m": float(errs_a.max()),
        "route_m": round(driven, 1),
        "scans": len(truth),
        "updates": len(times),
        "update_ms_median": 1000 * float(np.median(times)),
        "update_ms_p90": 1000 * float(np.percentile(times, 90)),
        "particles_median": float(np.median(counts)),
    }


def _car_pose(door, depth_in_m: float, yaw_offset: float) -> tuple[float, float, float]:
    """A pose inside the car, ``depth_in_m`` beyond the door line, facing the hallway (+ offset)."""
    nx, ny = door.inward_normal
    cx, cy = door.center
    return (cx + nx * depth_in_m, cy + ny * depth_in_m, float(math.atan2(-ny, -nx) + yaw_offset))


def _reloc_distance(
    building: Building,
    carried: CarriedPose,
    truth_start,
    door_to,
    rng: np.random.Generator,
    config: AmclParams,
) -> tuple[float, float]:
    """Drive out of the car on the new floor; (distance until relocalised for good, initial
    error)."""
    fmap = building.load_map(carried.to_floor)
    nx, ny = door_to.inward_normal
    ax, ay = door_to.along
    cx, cy = door_to.center
    out1 = (cx - nx * 2.0, cy - ny * 2.0)
    out2 = (cx - nx * 2.5 + ax * 1.5, cy - ny * 2.5 + ay * 1.5)
    route = plan_route(
        fmap.grid,
        fmap.resolution_m,
        fmap.origin[:2],
        [truth_start[:2], out1, out2],
        clearance_m=0.25,
        cell_m=0.15,
    )
    truth = drive_route(route, truth_start[2], speed_mps=0.4)
    truth[0] = truth_start
    amcl = Amcl(config, rng)
    relocalize(amcl, fmap.grid, fmap.resolution_m, fmap.origin[:2], carried)
    sim = ScanSimulator(fmap.grid, fmap.resolution_m, fmap.origin[:2])
    first_ok = None
    initial = pose_error(carried.pose, truth_start)[0]
    for driven, est, p, _, _ in _sim_drive(amcl, sim, truth, rng, start_odom=(5.0, -3.0, 1.0)):
        e, ye = pose_error(est, p)
        if e <= RELOC_POS_M and ye <= RELOC_YAW_RAD:
            first_ok = driven if first_ok is None else first_ok
        else:
            first_ok = None
    return (math.inf if first_ok is None else first_ok), initial


def bench_floor_switch(
    building: Building,
    floors: tuple[str, str] = ("2", "3"),
    seed: int = 0,
    trials: int = 2,
    config: AmclParams | None = None,
) -> dict:
    """Relocalisation after rides between two floors in every elevator serving both."""
    config = config or AmclParams()
    rng = np.random.default_rng(seed)
    res: dict[str, list[float]] = {"door": [], "transform": []}
    init: dict[str, list[float]] = {"door": [], "transform": []}
    for e in building.elevators_serving(*floors):
        for a, b in (floors, floors[::-1]):
            for _ in range(trials):
                truth_a = _car_pose(e.stops[a], 1.0, rng.uniform(-0.3, 0.3))
                est_cov = np.diag([0.05**2, 0.05**2, 0.02**2])
                est_a = tuple(np.asarray(truth_a) + rng.multivariate_normal(np.zeros(3), est_cov))
                t_b, _ = carry_by_door(truth_a, est_cov, e.stops[a], e.stops[b])
                truth_b = (
                    t_b[0] + rng.normal(0, 0.05),
                    t_b[1] + rng.normal(0, 0.05),
                    t_b[2] + rng.normal(0, 0.02),
                )
                for method, eid in (("door", e.id), ("transform", None)):
                    carried = carry_pose_detailed(est_a, est_cov, a, b, building, eid)
                    d, e0 = _reloc_distance(building, carried, truth_b, e.stops[b], rng, config)
                    res[method].append(d)
                    init[method].append(e0)
                    _log(
                        f"floor switch {a}->{b} via {e.id} ({method}): initial error {e0:.2f} m, "
                        f"relocalised after {d:.2f} m"
                    )
    out: dict[str, float | int] = {"floor_switch_trials": len(res["door"])}
    for method, key in (
        ("door", "floor_switch_reloc_m"),
        ("transform", "floor_switch_reloc_m_transform"),
    ):
        v = np.array(res[method])
        out[key] = float(v.max())
        out[key + "_median"] = float(np.median(v))
        out[f"floor_switch_initial_err_m_{method}"] = float(np.max(init[method]))
    return out


def run_all(
    building_path: str | Path = DEFAULT_BUILDING, seed: int = 0, quick: bool = False
) -> dict:
    """Every localization number, as merged into ``liftnav bench nav --json``."""
    building = load_building(building_path)
    _log("timing: 1000 particles, 60 beams, GDC floor 3")
    fixed = AmclParams(min_particles=1000, max_particles=1000)
    timing = bench_tracking(building, "3", seed, fixed, max_route_m=30.0 if quick else 60.0)
    _log(f"  median {timing['update_ms_median']:.2f} ms over {timing['updates']} updates")
    _log("tracking: default config along the floor 3 route")
    track = bench_tracking(
        building, "3", seed + 1, AmclParams(), max_route_m=40.0 if quick else None
    )
    _log(
        f"  rms {track['rms_m']:.3f} m, yaw {track['yaw_rms_deg']:.2f} deg over "
        f"{track['route_m']} m"
    )
    _log("floor switch between floors 2 and 3")
    fs = bench_floor_switch(building, ("2", "3"), seed + 2, trials=1 if quick else 2)
    return {
        "amcl_update_ms": round(timing["update_ms_median"], 3),
        "amcl_update_ms_p90": round(timing["update_ms_p90"], 3),
        "amcl_update_particles": 1000,
        "amcl_update_beams": fixed.laser_max_beams,
        "amcl_rms_m": round(track["rms_m"], 4),
        "amcl_yaw_rms_deg": round(track["yaw_rms_deg"], 3),
        "amcl_max_err_m": round(track["max_err_m"], 3),
        "amcl_route_m": track["route_m"],
        "amcl_particles_median": track["particles_median"],
        "amcl_kld_update_ms": round(track["update_ms_median"], 3),
        **{k: (round(v, 3) if isinstance(v, float) else v) for k, v in fs.items()},
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--building", default=str(DEFAULT_BUILDING), help="building.yaml (default: GDC)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--quick", action="store_true", help="shorter drives and fewer floor-switch trials"
    )


def run(args: argparse.Namespace) -> dict:
    return run_all(args.building, args.seed, args.quick)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m services.nav.bench.amcl", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    parser.add_argument(
        "--json",
        action="store_true",
        help="(always JSON; accepted for symmetry with liftnav bench)",
    )
    args = parser.parse_args(argv)
    if not Path(args.building).exists():
        print(
            f"bench_amcl: building file {args.building} not found (give --building)",
            file=sys.stderr,
        )
        return 2
    print(json.dumps(run(args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
