"""Core commands: ``router`` and ``building check``."""

from __future__ import annotations

import argparse
import signal
import threading
from pathlib import Path

from shared.net import DEFAULT_ENDPOINT


def register(cli) -> None:
    p = cli.command("router", _router)
    p.add_argument(
        "--endpoint",
        help=f"listen endpoint (default {DEFAULT_ENDPOINT}; "
        "with --config it replaces the file's listen endpoints)",
    )
    p.add_argument(
        "--config", help="a zenoh JSON5 router config file (see deploy/zenoh/router.json5)"
    )
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="link to another router (a robot's router to its building's: deploy/fleet.yaml), "
        "repeatable",
    )
    p = cli.group_command("building", "check", _check)
    p.add_argument("file", help="path to building.yaml")


def _router(args: argparse.Namespace) -> int:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.config and not Path(args.config).is_file():
        from shared.cli import CliError

        raise CliError(f"--config {args.config}: no such file (see deploy/zenoh/router.json5)")
    from shared.bus import BusError, check_endpoint

    for ep in args.connect:
        try:
            check_endpoint(ep)
        except (BusError, ValueError) as exc:
            from shared.cli import CliError

            raise CliError(f"--connect {ep}: {exc}") from None
    from shared.bus import run_router  # zenoh only for the command that needs it

    run_router(
        args.endpoint or ("" if args.config else DEFAULT_ENDPOINT), stop, args.config, args.connect
    )
    return 0


def _check(args: argparse.Namespace) -> int:
    from shared.building_check import check_building

    problems = check_building(args.file)
    errors = [p for p in problems if p.severity == "error"]
    for p in problems:
        print(p)
    if errors:
        print(f"{len(errors)} error(s), {len(problems) - len(errors)} warning(s) in {args.file}")
        return 1
    print(f"ok: {args.file} ({len(problems)} warning(s))")
    return 0
