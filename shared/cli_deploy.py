"""``liftnav up [DEPLOYMENT] | down [DEPLOYMENT] | status [DEPLOYMENT]`` (supervisord wrappers) and
the live-service table of ``liftnav status``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from shared.deploy import (
    DeployError,
    Deployment,
    down,
    load_deployment,
    program_states,
    resolve,
    running_deployment,
    up,
)


def register(cli) -> None:
    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "deployment",
            nargs="?",
            default="sim",
            help="deployment name under deploy/ or a YAML path (default: sim)",
        )
        p.add_argument("--run-dir", help="run state folder (default: runs/<name>/ beside deploy/)")

    p = cli.command("up", _up)
    common(p)
    p.add_argument("--endpoint", help="override the deployment's router endpoint")
    p.add_argument(
        "--wait-s",
        type=float,
        default=30.0,
        help="how long to wait for every program to be RUNNING",
    )
    p.add_argument(
        "--var",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set one of the deployment's vars (e.g. start=3:414a), repeatable",
    )
    p.add_argument(
        "--secure",
        action="store_true",
        help="credentials per service and access rules on the router (the file's `security:`)",
    )
    p = cli.command("down", _down)
    common(p)
    p = cli.command("status", _status)
    common(p)
    p.add_argument("--endpoint", help="router to ask (default: the running deployment's)")
    p.add_argument("--wait-s", type=float, default=1.5, help="how long to collect Health messages")
    p.add_argument("--no-bus", action="store_true", help="only supervisord's view")


def _load(args: argparse.Namespace, endpoint: str | None = None) -> Deployment:
    from shared.cli import CliError

    variables = {}
    for item in getattr(args, "var", []):
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise CliError(f"--var {item!r}: write NAME=VALUE, e.g. --var start=3:414a")
        variables[name] = value
    try:
        if (
            args.run_dir and endpoint is None and not variables
        ):  # the one started there, with its vars
            started = running_deployment(Path(args.run_dir).resolve())
            if started is not None:
                return started
        d = load_deployment(
            resolve(args.deployment),
            endpoint=endpoint,
            run_dir=args.run_dir,
            variables=variables,
            secure=True if getattr(args, "secure", False) else None,
        )
        if endpoint is None:  # a running deployment remembers the endpoint it was started with
            d = running_deployment(d.run_dir) or d
        return d
    except DeployError as exc:
        raise CliError(str(exc)) from None


def _print_states(d: Deployment, states: dict[str, tuple[str, int]] | None) -> None:
    if states is None:
        print(f"deployment {d.name}: not running")
        return
    print(f"deployment {d.name}: supervisord in {d.run_dir} (router {d.endpoint})")
    host = ""
    for name, (state, pid) in states.items():
        if ":" in name and name.split(":", 1)[0] != host:  # a fleet: each host is a group
            host = name.split(":", 1)[0]
            addr = next(
                (
                    p.command.split("--endpoint ", 1)[1].split()[0]
                    for p in d.programs
                    if p.host == host and "--endpoint " in p.command
                ),
                "",
            )
            print(f"  host {host}{f' ({addr})' if addr else ''}")
        print(f"  {'  ' if host else ''}{name:<24} {state:<10} pid {pid}")


def _up(args: argparse.Namespace) -> int:
    from shared.cli import CliError

    d = _load(args, args.endpoint)
    try:
        states = up(d, args.wait_s)
    except DeployError as exc:
        raise CliError(str(exc)) from None
    _print_states(d, states)
    bad = [n for n, (s, _) in states.items() if s != "RUNNING"]
    if bad or len(states) < len(d.programs):
        print(
            f"not running after {args.wait_s:.0f} s: {', '.join(bad) or 'some programs'}; "
            f"logs in {d.run_dir / 'logs'}"
        )
        return 1
    print(
        f"up; logs in {d.run_dir / 'logs'}; `liftnav status {args.deployment}` shows health, "
        f"`liftnav down {args.deployment}` stops"
    )
    return 0


def _down(args: argparse.Namespace) -> int:
    d = _load(args)
    if not down(d):
        print(f"deployment {d.name}: not running")
        return 0
    print(f"deployment {d.name}: stopped")
    return 0


def _status(args: argparse.Namespace) -> int:
    d = _load(args, args.endpoint)
    _print_states(d, program_states(d))
    if args.no_bus:
        return 0
    from shared.bus import BusError, ZenohBus  # zenoh and numpy only for the live table
    from shared.status import StatusCollector, format_table

    try:
        from shared.security import operator_auth

        bus = ZenohBus.connect(d.endpoint, wait_s=5.0, auth_file=operator_auth(d))
    except BusError as exc:
        print(f"live services: none ({exc})")
        return 1
    try:
        col = StatusCollector(bus)
        time.sleep(max(args.wait_s, 0.0))
        print()
        print(format_table(col.rows()))
        col.close()
    finally:
        bus.close()
    return 0


__all__ = ["register", "Path"]
