"""``liftnav``: the one command-line entry point (ARCHITECTURE section 7).

Commands come from plugin modules, each with ``register(cli: Cli)``; a service adds its own
commands in ``services/<name>/cli.py`` without touching this file. ``liftnav bench <part>``
dispatches to ``BENCH_PARTS[part]``: a module with ``add_arguments(parser)`` and
``run(args) -> dict`` whose result is printed as one JSON object.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import logging
import sys
from collections.abc import Callable

COMMAND_MODULES = [
    "shared.cli_core",
    "shared.cli_log",
    "shared.cli_deploy",
    "services.recorder.cli",
    "services.hw_bridge.cli",
    "services.elevator_monitor.cli",
    "services.map_mux.cli",
    "services.people_tracker.cli",
    "services.nav.cli",
    "services.task_planner.cli",
]

BENCH_PARTS = {
    "bus": "shared.bench_bus",
    "recorder": "services.recorder.bench",
    "recorder-faults": "services.recorder.bench_faults",
    "sim": "services.hw_bridge.bench",
    "elevator": "services.elevator_monitor.bench",
    "align": "services.map_mux.bench",
    "people": "services.people_tracker.bench",
    "nav": "services.nav.bench",
    "mission": "services.task_planner.bench",
}


class CliError(Exception):
    """Bad input on the command line: printed as one line, exit status 2."""


class Cli:
    def __init__(self) -> None:
        self.parser = argparse.ArgumentParser(prog="liftnav", description="liftnav: multi-floor elevator navigation for wheeled robots.")
        self.parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
        self.sub = self.parser.add_subparsers(dest="command", metavar="COMMAND")
        self._groups: dict[str, argparse._SubParsersAction] = {}

    def command(self, name: str, help: str, func: Callable[[argparse.Namespace], int | None]) -> argparse.ArgumentParser:
        """A top-level command; returns its parser for arguments."""
        p = self.sub.add_parser(name, help=help, description=help)
        p.set_defaults(func=func)
        return p

    def group_command(self, group: str, name: str, help: str, func: Callable[[argparse.Namespace], int | None], group_help: str = "") -> argparse.ArgumentParser:
        """A command under a group (``liftnav building check``); the group is made on first use."""
        if group not in self._groups:
            gp = self.sub.add_parser(group, help=group_help or f"{group} commands", description=group_help or f"{group} commands")
            gp.set_defaults(func=lambda a, gp=gp: (gp.print_help(), 2)[1])
            self._groups[group] = gp.add_subparsers(dest=f"{group}_command", metavar="SUBCOMMAND")
        p = self._groups[group].add_parser(name, help=help, description=help)
        p.set_defaults(func=func)
        return p


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def build_cli() -> Cli:
    cli = Cli()
    for mod in COMMAND_MODULES:
        if _available(mod):
            importlib.import_module(mod).register(cli)
    bench = cli.command("bench", "run a benchmark and print one JSON object", _run_bench)
    parts = bench.add_subparsers(dest="part", metavar="PART")
    for part, mod in BENCH_PARTS.items():
        if _available(mod):
            m = importlib.import_module(mod)
            bp = parts.add_parser(part, help=(m.__doc__ or part).strip().splitlines()[0], description=(m.__doc__ or part).strip())
            bp.add_argument("--json", action="store_true", help="print only the JSON object (progress goes to stderr)")
            bp.add_argument("--out", help="also write the JSON object to this file")
            m.add_arguments(bp)
            bp.set_defaults(bench_run=m.run)
    return cli


def _run_bench(args: argparse.Namespace) -> int:
    if not getattr(args, "bench_run", None):
        raise CliError("name a part: liftnav bench {" + ",".join(p for p, m in BENCH_PARTS.items() if _available(m)) + "}")
    result = args.bench_run(args)
    text = json.dumps(result, indent=None if args.json else 2, sort_keys=False)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    cli = build_cli()
    args = cli.parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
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
    sys.exit(main())
