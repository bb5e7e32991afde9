"""``liftnav elevator calibrate LOG.mcap ... [--write FILE]``: Pa per floor from recorded rides."""

from __future__ import annotations

import argparse
import json


def register(cli) -> None:
    p = cli.group_command("elevator", "calibrate", _calibrate)
    p.add_argument("logs", nargs="+", help="MCAP log files or folders (rides on different days)")
    p.add_argument(
        "--robot", default="*", help="robot id whose sensor/pressure to use (default: every robot)"
    )
    p.add_argument(
        "--building",
        help="building.yaml: floor levels for simulator truth labels, and the prior Pa/floor",
    )
    p.add_argument(
        "--prior-pa",
        type=float,
        help="Pa per floor used to count floors of rides the log does not label "
        "(default: building's, else 48)",
    )
    p.add_argument(
        "--write",
        metavar="FILE",
        help="write the calibration YAML the monitor reads (its calibration_file)",
    )


def _calibrate(args: argparse.Namespace) -> int:
    from services.elevator_monitor.calibrate import (
        CalibrationError,
        calibrate_logs,
        write_calibration,
    )
    from shared.building import BuildingError, load_building
    from shared.cli import CliError
    from shared.mcaplog import LogError

    levels, prior = None, args.prior_pa
    if args.building:
        try:
            b = load_building(args.building)
        except BuildingError as exc:
            raise CliError(f"{args.building}: {str(exc).splitlines()[0]}") from None
        levels = {f: fl.level for f, fl in b.floors.items()}
        prior = prior or b.pressure_per_floor_pa
    if prior is not None and not prior > 0:
        raise CliError(f"--prior-pa must be positive, got {prior}")
    try:
        result = calibrate_logs(args.logs, args.robot, prior or 48.0, levels)
    except (CalibrationError, LogError) as exc:
        raise CliError(str(exc)) from None
    if args.write:
        write_calibration(result, args.write)
    summary = {k: v for k, v in result.items() if k != "rides_detail"}
    if args.write:
        summary["written"] = args.write
    print(json.dumps(summary, indent=2))
    return 0
