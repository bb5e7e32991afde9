"""``liftnav mission``: send a goal to a robot's task_planner and follow it."""

from __future__ import annotations

import argparse

from shared.bus import DEFAULT_ENDPOINT, BusError, ZenohBus
from shared.cli import CliError


def register(cli) -> None:
    p = cli.command("mission", _mission)
    p.add_argument(
        "--to",
        required=True,
        metavar="FLOOR:LOC",
        help="target: FLOOR:LOCATION (9:office_905) or FLOOR:X,Y[,YAW]",
    )
    p.add_argument("--robot", default="r1", help="robot id (default r1)")
    p.add_argument(
        "--endpoint", default=DEFAULT_ENDPOINT, help=f"zenoh router (default {DEFAULT_ENDPOINT})"
    )
    p.add_argument(
        "--timeout-s",
        type=float,
        default=900.0,
        help="cancel the mission after this much mission (sim) time (default 900)",
    )
    p.add_argument(
        "--auth",
        metavar="FILE",
        help="credentials of a secured deployment (its run folder's security/operator.json; "
        "default: the file LIFTNAV_ZENOH_AUTH names)",
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON line")


def _mission(args: argparse.Namespace) -> int:
    from services.task_planner.mission import MissionError, parse_target, print_report, run_mission
    from shared.keys import validate_id

    try:  # bad input is said before waiting for a router
        parse_target(args.to)
        validate_id("robot", args.robot)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if not args.timeout_s > 0:
        raise CliError(f"--timeout-s must be a positive number of seconds, got {args.timeout_s}")
    try:
        bus = ZenohBus.connect(args.endpoint, wait_s=10.0, name="mission", auth_file=args.auth)
    except BusError as exc:
        raise CliError(str(exc)) from None
    try:
        report = run_mission(bus, args.robot, args.to, args.timeout_s)
    except MissionError as exc:
        raise CliError(str(exc)) from None
    finally:
        bus.close()
    print_report(report, args.json)
    return 0 if report["success"] else 1
