"""``liftnav``: the one command-line entry point (ARCHITECTURE section 7).

Every command is a row of ``COMMANDS`` (its path, the module that implements it, one line of
help) and every benchmark a row of ``BENCH_PARTS``; ``liftnav --help`` is built from these
tables alone, and running a command imports only its own module, whose ``register(cli)`` adds
the command's arguments (``cli.command(name, func)`` or ``cli.group_command(group, name, func)``).
A bench module has ``add_arguments(parser)`` and ``run(args) -> dict``, printed as one JSON
object. ``tests/shared/test_cli.py`` checks that every row's module registers exactly its row.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Callable

COMMANDS: dict[str, tuple[str, str]] = {
    "router": ("shared.cli_core", "run the zenoh router (router mode) until interrupted"),
    "up": (
        "shared.cli_deploy",
        "start a deployment under supervisord (router, recorder, services)",
    ),
    "down": ("shared.cli_deploy", "stop a deployment and its supervisord"),
    "status": (
        "shared.cli_deploy",
        "programs of a deployment (supervisord) and every live service with its latest Health",
    ),
    "mission": (
        "services.task_planner.cli",
        "send a task goal to a robot, follow it with progress, print a JSON report",
    ),
    "view": (
        "shared.cli_view",
        "serve a running deployment live to Foxglove (WebSocket, loopback); "
        "goals from Foxglove go to task/goal",
    ),
    "demo": (
        "missions.demo",
        "run the whole system on a simulated building: one elevator mission "
        "(or a fleet: --robots N), a JSON report",
    ),
    "demo-traffic": (
        "services.recorder.cli",
        "router + recorder + sample traffic for ~10 s, then `log info` of the recording",
    ),
    "align": (
        "services.map_mux.cli",
        "align floor maps from their common features "
        "(PSO as the paper, closed form, RANSAC, ICP refine)",
    ),
    "building check": (
        "shared.cli_core",
        "validate a building file and its maps; print every problem",
    ),
    "building generate": (
        "services.hw_bridge.cli",
        "write a synthetic office building (maps, elevators, locations) and its sim truth",
    ),
    "building import-rmf": (
        "shared.rmf.cli",
        "convert an Open-RMF traffic-editor building.yaml into a liftnav building "
        "(maps, lifts, alignment)",
    ),
    "building export-rmf": (
        "shared.rmf.cli",
        "write a liftnav building as an Open-RMF traffic-editor building.yaml "
        "(one drawing per floor)",
    ),
    "security check": (
        "shared.security_check",
        "every host, listener, link, subject and access rule of a deployment; what is left open",
    ),
    "sim snapshot": (
        "services.hw_bridge.cli",
        "run the simulator a few seconds and draw one floor top-down as a PNG",
    ),
    "sim unplug": (
        "services.hw_bridge.cli",
        "unplug an emulated device of a running simulated robot "
        "(its driver reports it and reconnects)",
    ),
    "sim plug": (
        "services.hw_bridge.cli",
        "plug an emulated device of a running simulated robot back in",
    ),
    "elevator calibrate": (
        "services.elevator_monitor.cli",
        "estimate the pressure per floor and its spread from recorded rides (MCAP logs)",
    ),
    "log info": ("shared.cli_log", "channels, counts, rates and duration of a log"),
    "log cat": ("shared.cli_log", "print decoded messages as JSON lines"),
    "log replay": ("shared.cli_log", "republish a log with its original timing"),
    "log diff": (
        "shared.cli_log",
        "compare two logs per key: counts and the first differing message",
    ),
    "log export": (
        "shared.cli_log",
        "one JSON-lines or CSV file per key into a folder, or a Foxglove-ready MCAP",
    ),
    "log plot": (
        "shared.cli_log",
        "the mission at a glance: "
        "phases, floor, doors, speed, nearest person, CPU by service (PNG)",
    ),
    "log rerun": (
        "shared.cli_rerun",
        "run one service again over a log; where its outputs part from it",
    ),
}
GROUPS: dict[str, str] = {
    "building": "building files: check, generate, import-rmf, export-rmf",
    "security": "bus security of a deployment: check",
    "sim": "simulator tools: snapshot, unplug, plug",
    "elevator": "elevator monitor tools: calibrate",
    "log": "recorded logs (MCAP): info, cat, replay, diff, export, plot, rerun",
}
BENCH_PARTS: dict[str, tuple[str, str]] = {
    "bus": ("shared.bench.bus", "zenoh bus: round trip and throughput between processes"),
    "cli": (
        "shared.bench.cli_startup",
        "start-up time of liftnav commands (wall and -X importtime), medians",
    ),
    "recorder": (
        "services.recorder.bench.run",
        "recorder: sustained rate and a burst, every message accounted for",
    ),
    "recorder-faults": (
        "services.recorder.bench.faults",
        "recorder under faults: full disk, unwritable folder, retention, corrupt chunks",
    ),
    "sim": (
        "services.hw_bridge.bench.run",
        "simulator: CPU and real-time factor of one robot's sensors",
    ),
    "crowd": (
        "services.hw_bridge.bench.crowd",
        "simulated crowd alone with a parked robot: door holds, stalled people, livelocks",
    ),
    "drivers": (
        "services.hw_bridge.bench.drivers",
        "device drivers: CPU against their emulators, Health latency of a fault",
    ),
    "elevator": (
        "services.elevator_monitor.bench.run",
        "elevator monitor: door state accuracy and floor detection",
    ),
    "align": ("services.map_mux.bench.run", "map alignment methods and map switch latency"),
    "people": (
        "services.people_tracker.bench.run",
        "people tracker: detection and tracking (CLEAR MOT) in the simulator",
    ),
    "lantern": (
        "services.people_tracker.bench.lantern",
        "hall-lantern reader: car arrivals read right in the simulator's camera frames",
    ),
    "nav": (
        "services.nav.bench.run",
        "navigation: localisation, planning and driving in the simulator",
    ),
    "mission": (
        "missions.bench",
        "whole-system missions on a generated building: success, phases, CPU",
    ),
    "faults": (
        "missions.faults",
        "missions with one service or the router killed (SIGKILL) in a random phase",
    ),
    "view": (
        "shared.bench.view",
        "liftnav view: CPU while serving the full robot to a Foxglove client",
    ),
    "rmf": (
        "shared.bench.rmf",
        "Open-RMF import/export: lift doors, level alignment and the round trip",
    ),
    "map_fleet": (
        "services.map_mux.bench.fleet",
        "map_mux serving a fleet: switch latency, 50 robots changing floors over 20 floors",
    ),
    "fleet": (
        "missions.fleet_bench",
        "fleets of 1..N robots on the same missions: mission time and elevator wait against N",
    ),
}


class CliError(Exception):
    """Bad input on the command line: printed as one line, exit status 2."""


class Cli:
    """The parser; only the commands named in ``only`` are registered for real (the rest are
    one-line stubs for the help)."""

    def __init__(self, only: str = "") -> None:
        self.only = only
        self.parser = argparse.ArgumentParser(
            prog="liftnav",
            description="liftnav: multi-floor elevator navigation for wheeled robots.",
        )
        self.parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
        self.sub = self.parser.add_subparsers(dest="command", metavar="COMMAND")
        self._groups: dict[str, argparse._SubParsersAction] = {}
        self.registered: list[str] = []

    def command(
        self, name: str, func: Callable[[argparse.Namespace], int | None]
    ) -> argparse.ArgumentParser:
        """A top-level command; returns its parser for arguments."""
        return self._add(name, func)

    def group_command(
        self, group: str, name: str, func: Callable[[argparse.Namespace], int | None]
    ) -> argparse.ArgumentParser:
        """A command under a group (``liftnav building check``)."""
        return self._add(f"{group} {name}", func)

    def _add(self, path: str, func: Callable | None) -> argparse.ArgumentParser:
        if path not in COMMANDS and not path.startswith("bench"):
            raise CliError(f"command {path!r} is not in shared.cli.COMMANDS")
        if self.only and path != self.only:
            return argparse.ArgumentParser(add_help=False)  # another command of the same module
        self.registered.append(path)
        help_ = COMMANDS[path][1] if path in COMMANDS else ""
        group, _, name = path.rpartition(" ")
        holder = self._group(group) if group else self.sub
        p = holder.add_parser(name, help=help_, description=help_)
        p.set_defaults(func=func)
        return p

    def _group(self, group: str) -> argparse._SubParsersAction:
        if group not in self._groups:
            gh = GROUPS.get(group, f"{group} commands")
            gp = self.sub.add_parser(group, help=gh, description=gh)
            gp.set_defaults(func=lambda a, gp=gp: (gp.print_help(), 2)[1])
            self._groups[group] = gp.add_subparsers(dest=f"{group}_command", metavar="SUBCOMMAND")
        return self._groups[group]

    def stubs(self) -> None:
        """A help-only parser for every command not registered for real."""
        for path in COMMANDS:
            if (
                path not in self.registered
                and not path.startswith(self.only + " ")
                and path != self.only
            ):
                group, _, name = path.rpartition(" ")
                (self._group(group) if group else self.sub).add_parser(name, help=COMMANDS[path][1])
        if "bench" not in self.registered:
            self.sub.add_parser("bench", help="run a benchmark and print one JSON object")


def command_path(argv: list[str]) -> str:
    """The command the arguments name (``"building check"``, ``"up"``, ``"bench"``) or ""."""
    words = [a for a in argv if not a.startswith("-")]
    if not words:
        return ""
    if words[0] in GROUPS and len(words) > 1 and f"{words[0]} {words[1]}" in COMMANDS:
        return f"{words[0]} {words[1]}"
    return words[0] if words[0] in COMMANDS or words[0] == "bench" else ""


def build_cli(argv: list[str]) -> Cli:
    path = command_path(argv)
    cli = Cli(only=path)
    if path == "bench":
        _bench(cli, argv)
    elif path:
        importlib.import_module(COMMANDS[path][0]).register(cli)
    cli.stubs()
    return cli


def _bench(cli: Cli, argv: list[str]) -> None:
    bench = cli.sub.add_parser(
        "bench",
        help="run a benchmark and print one JSON object",
        description="run a benchmark and print one JSON object",
    )
    bench.set_defaults(func=_run_bench)
    cli.registered.append("bench")
    parts = bench.add_subparsers(dest="part", metavar="PART")
    words = [a for a in argv if not a.startswith("-")]
    chosen = words[1] if len(words) > 1 else ""
    for part, (module, help_) in BENCH_PARTS.items():
        bp = parts.add_parser(part, help=help_, description=help_)
        if part != chosen:
            continue
        m = importlib.import_module(module)
        bp.description = (m.__doc__ or help_).strip()
        bp.add_argument(
            "--json",
            action="store_true",
            help="print only the JSON object (progress goes to stderr)",
        )
        bp.add_argument("--out", help="also write the JSON object to this file")
        m.add_arguments(bp)
        bp.set_defaults(bench_run=m.run)


def _run_bench(args: argparse.Namespace) -> int:
    if not getattr(args, "bench_run", None):
        raise CliError("name a part: liftnav bench {" + ",".join(BENCH_PARTS) + "}")
    result = args.bench_run(args)
    text = json.dumps(result, indent=None if args.json else 2, sort_keys=False)
    print(text)
    if args.out:
        try:
            with open(args.out, "w") as f:
                f.write(text + "\n")
        except OSError as exc:
            raise CliError(f"--out {args.out}: {exc.strerror}") from None
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        cli = build_cli(argv)
    except CliError as exc:
        print(f"liftnav: error: {exc}", file=sys.stderr)
        return 2
    args = cli.parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    if not getattr(args, "func", None):
        cli.parser.print_help()
        return 2
    try:
        rc = args.func(args)
    except CliError as exc:
        print(f"liftnav: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    # ``python -m shared.cli`` runs this file as __main__, a second copy of the module whose
    # CliError the commands (importing shared.cli) do not raise: run the imported one's main
    from shared.cli import main as imported_main

    sys.exit(imported_main())
