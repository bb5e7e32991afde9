"""``liftnav building import-rmf`` and ``liftnav building export-rmf``: Open-RMF traffic-editor
buildings in and out. The converters load inside the commands (numpy, scipy, PIL)."""

from __future__ import annotations

import argparse
import json
import sys
import time


def register(cli) -> None:
    p = cli.group_command("building", "import-rmf", _import)
    p.add_argument("file", metavar="FILE.building.yaml", help="the traffic-editor building file")
    p.add_argument(
        "--out",
        required=True,
        help="output folder: building.yaml and maps/<floor>/<floor>.{yaml,pgm}",
    )
    p.add_argument(
        "--resolution", type=float, default=0.05, help="map cell size in metres (default 0.05)"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print a JSON summary (warnings included) instead of lines",
    )
    p = cli.group_command("building", "export-rmf", _export)
    p.add_argument("file", metavar="BUILDING", help="the liftnav building.yaml")
    p.add_argument(
        "--out",
        required=True,
        help="output folder: <name>.building.yaml and one <floor>.png per floor",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary instead of lines")


def _report(args: argparse.Namespace, summary: dict, warnings: list) -> None:
    if args.json:
        print(json.dumps({**summary, "warnings": [str(w) for w in warnings]}))
        return
    for w in warnings:
        print(w, file=sys.stderr)
    print(" ".join(f"{k}={v}" for k, v in summary.items()))


def _import(args: argparse.Namespace) -> int:
    from shared.building_check import check_building
    from shared.cli import CliError
    from shared.rmf.importer import convert, write
    from shared.rmf.model import RmfError, load_rmf

    if not 0.01 <= args.resolution <= 0.5:
        raise CliError(f"--resolution must be in [0.01, 0.5] m, got {args.resolution}")
    t0 = time.monotonic()
    try:
        rmf = load_rmf(args.file)
    except RmfError as exc:
        raise CliError(str(exc.problems[0])) from None
    print(
        f"importing {args.file}: {len(rmf.levels)} levels, {len(rmf.lifts)} lifts", file=sys.stderr
    )
    result = convert(rmf, args.resolution)
    try:
        path = write(result, args.out, str(args.file), args.resolution)
    except OSError as exc:
        raise CliError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    errors = [p for p in check_building(path) if p.severity == "error"]
    for p in errors:
        print(p, file=sys.stderr)
    b = result.building
    summary = {
        "wrote": str(path),
        "floors": len(b["floors"]),
        "elevators": len(b["elevators"]),
        "locations": sum(len(f["locations"]) for f in b["floors"]),
        "warnings": len(result.warnings),
        "check_errors": len(errors),
        "seconds": round(time.monotonic() - t0, 1),
    }
    _report(args, summary, result.warnings)
    return 1 if errors else 0


def _export(args: argparse.Namespace) -> int:
    from shared.building import BuildingError, load_building
    from shared.cli import CliError
    from shared.rmf.exporter import export_building

    try:
        b = load_building(args.file)
        path, warnings = export_building(b, args.out)
    except BuildingError as exc:
        raise CliError(str(exc.problems[0]) if exc.problems else str(exc)) from None
    except OSError as exc:
        raise CliError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    _report(
        args,
        {
            "wrote": str(path),
            "levels": len(b.floors),
            "lifts": len(b.elevators),
            "warnings": len(warnings),
        },
        warnings,
    )
    return 0
