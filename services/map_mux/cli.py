"""``liftnav align``: align one floor's map frame into another's, or every floor into the building
frame."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from services.map_mux.alignment import align_all, align_floors, save_alignment, sidecar_path
from services.map_mux.config import MapMuxConfig
from services.map_mux.core_align import METHODS, AlignmentError, AlignResult
from shared.building import Building, BuildingError, load_building
from shared.cli import CliError
from shared.config import ConfigError, load_config

CONVENTION = "p_to = R(yaw_rad) p_from + (x_m, y_m)"


def register(cli) -> None:
    p = cli.command("align", _align)
    p.add_argument("building", help="building.yaml")
    p.add_argument("--floor", help="the floor to move (F)")
    p.add_argument(
        "--to", help="the floor whose frame to move into (G); default: the reference floor"
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default=None,
        help="pso | closed | ransac | refine (default: refine with --all, closed otherwise)",
    )
    p.add_argument(
        "--all",
        action="store_true",
        help="align every floor into the reference floor (the building frame)",
    )
    p.add_argument(
        "--write",
        action="store_true",
        help="with --all: store the transforms in the sidecar file map_mux loads",
    )
    p.add_argument(
        "--out", help="sidecar path for --write (default: alignment.yaml beside the building file)"
    )
    p.add_argument(
        "--config",
        help="map_mux params YAML for the alignment settings (deploy/params/map_mux.yaml)",
    )
    p.add_argument("--seed", type=int, default=0, help="RNG seed of PSO / RANSAC")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", help="write a PNG of both maps overlaid after alignment")


def result_json(r: AlignResult, floor_from: str, floor_to: str, elapsed_ms: float) -> dict:
    out = {
        "from": floor_from,
        "to": floor_to,
        "method": r.method,
        "x_m": r.transform.x,
        "y_m": r.transform.y,
        "yaw_rad": r.transform.yaw,
        "yaw_deg": math.degrees(r.transform.yaw),
        "rms_m": r.rms_m,
        "cost_j": r.cost_j,
        "n_features": len(r.names),
        "residuals_m": r.residuals_by_name(),
        "outliers": r.outliers(),
        "iterations": r.iterations,
        "elapsed_ms": elapsed_ms,
        "convention": CONVENTION,
    }
    if r.detail:
        out["detail"] = r.detail
    if len(r.trace):
        out["trace_j"] = [float(v) for v in r.trace]
    return out


def _load(args: argparse.Namespace) -> tuple[Building, MapMuxConfig]:
    try:
        b = load_building(args.building)
        cfg = load_config(MapMuxConfig, args.config)
    except BuildingError as exc:
        raise CliError(
            f"{args.building}: {len(exc.problems)} problem(s), first: "
            f"{exc.problems[0] if exc.problems else exc}"
        ) from None
    except ConfigError as exc:
        raise CliError(str(exc)) from None
    return b, cfg


def _align(args: argparse.Namespace) -> int:
    b, cfg = _load(args)
    rng = np.random.default_rng(args.seed)
    settings = cfg.align
    if args.all:
        return _align_all(args, b, rng, settings)
    if args.write:
        raise CliError("--write stores every floor's transform: use it with --all")
    if not args.floor:
        raise CliError("name the floor to align with --floor F (and --to G), or use --all")
    to = args.to or b.reference_floor
    method = args.method or "closed"
    t0 = time.perf_counter()
    try:
        r = align_floors(b, args.floor, to, method, rng, settings)
    except AlignmentError as exc:
        raise CliError(str(exc)) from None
    except KeyError as exc:
        raise CliError(str(exc.args[0])) from None
    except (BuildingError, OSError) as exc:
        raise CliError(
            f"cannot load a map of floor {args.floor!r} or {to!r}: {str(exc).splitlines()[0]}"
        ) from None
    out = result_json(r, args.floor, to, (time.perf_counter() - t0) * 1e3)
    if args.plot:
        _plot(b, args.floor, to, r, args.plot)
        out["plot"] = args.plot
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{args.floor} -> {to} ({method}): x {r.transform.x:+.4f} m, "
            f"y {r.transform.y:+.4f} m, yaw {math.degrees(r.transform.yaw):+.4f} deg; "
            f"rms {r.rms_m:.3f} m over {len(r.names)} features"
        )
        for n, v in r.residuals_by_name().items():
            print(f"  {n:32s} {v:.3f} m{'  OUTLIER' if n in r.outliers() else ''}")
        if r.detail.get("reason"):
            print(f"  refine: {r.detail['reason']}")
    return 0


def _align_all(args, b: Building, rng, settings) -> int:
    method = args.method or "refine"
    frames, problems = align_all(b, method, rng, settings)
    out = {
        "building": b.name,
        "reference_floor": b.reference_floor,
        "method": method,
        "convention": CONVENTION,
        "transforms": {
            f: {
                "x_m": ln.transform.x,
                "y_m": ln.transform.y,
                "yaw_rad": ln.transform.yaw,
                "rms_m": ln.rms_m,
                "method": ln.method,
            }
            for f, ln in frames.to_reference.items()
        },
        "problems": problems,
    }
    if args.write:
        path = Path(args.out) if args.out else sidecar_path(b.path)
        try:
            save_alignment(path, b.name, frames)
        except OSError as exc:
            raise CliError(f"cannot write {path}: {exc.strerror or exc}; give --out PATH") from None
        out["written"] = str(path)
    if args.json:
        print(json.dumps(out))
    else:
        for f, t in out["transforms"].items():
            print(
                f"{f} -> {b.reference_floor}: x {t['x_m']:+.4f} m, y {t['y_m']:+.4f} m, yaw "
                f"{math.degrees(t['yaw_rad']):+.4f} deg ({t['method']}, rms {t['rms_m']:.3f} m)"
            )
        if "written" in out:
            print(f"wrote {out['written']}")
    for f, why in problems.items():
        print(f"liftnav: floor {f!r} not aligned: {why}", file=sys.stderr)
    return 1 if problems else 0


def _plot(b: Building, f: str, g: str, r: AlignResult, path: str) -> None:
    from services.map_mux.plot import plot_overlay

    _, src, dst = b.common_features(f, g)
    try:
        plot_overlay(
            b.load_map(f),
            b.load_map(g),
            r.transform,
            path,
            f"floor {f} -> {g} ({r.method}, rms {r.rms_m:.3f} m)",
            src,
            dst,
        )
    except OSError as exc:
        raise CliError(f"cannot write plot {path}: {exc.strerror or exc}") from None
