"""The ``__main__`` of every service: arguments, logging, bus, clock, signals, the tick loop.

    def main(argv=None):
        return run_service("map_mux", build, argv, period_s=0.1, needs_building=True)

``build(ctx) -> node`` wires the node from a ``ServiceContext`` (args, bus, clock, building);
the node needs ``tick()`` and ``close()``, and may have ``start()``. SIGTERM and SIGINT stop
the loop cleanly; a router that is not up yet is waited for (with one log line).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from shared.building import Building, BuildingError, load_building
from shared.bus import DEFAULT_ENDPOINT, Bus, ZenohBus
from shared.clock import Clock, SimClock, WallClock
from shared.node import run_periodic


@dataclass
class ServiceContext:
    args: argparse.Namespace
    bus: Bus
    clock: Clock
    building: Building | None
    stop: threading.Event


def service_parser(name: str, needs_building: bool = False, description: str = "") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"python -m services.{name}", description=description or f"liftnav {name} service")
    p.add_argument("--config", help=f"params YAML (default: built-in defaults; see deploy/params/{name}.yaml)")
    p.add_argument("--robot", default="r1", help="robot id used in key expressions (default r1)")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help=f"zenoh router endpoint (default {DEFAULT_ENDPOINT})")
    p.add_argument("--use-sim-time", action="store_true", help="follow liftnav/sim/clock instead of the wall clock")
    p.add_argument("--building", required=needs_building, help="building.yaml" + ("" if needs_building else " (optional)"))
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def run_service(
    name: str,
    build: Callable[[ServiceContext], Any],
    argv: list[str] | None = None,
    period_s: float = 0.1,
    needs_building: bool = False,
    parser: argparse.ArgumentParser | None = None,
) -> int:
    parser = parser or service_parser(name, needs_building)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format=f"%(asctime)s {name}[{args.robot}] %(levelname)s %(message)s")
    log = logging.getLogger(f"liftnav.{name}")
    building = None
    if args.building:
        try:
            building = load_building(args.building)
        except BuildingError as exc:
            print(f"{name}: bad building file {args.building}:\n{exc}", file=sys.stderr)
            return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = ZenohBus.connect(args.endpoint, name=name)
    clock: Clock = SimClock(bus) if args.use_sim_time else WallClock()
    try:
        try:
            node = build(ServiceContext(args, bus, clock, building, stop))
        except (ValueError, OSError) as exc:  # config and file errors: one line, non-zero exit
            print(f"{name}: {exc}", file=sys.stderr)
            return 2
        if hasattr(node, "start"):
            node.start()
        log.info("%s up (robot %s, router %s%s)", name, args.robot, args.endpoint, ", sim time" if args.use_sim_time else "")
        try:
            run_periodic(period_s, node.tick, stop, getattr(getattr(node, "node", None), "stats", None))
        finally:
            node.close()
    finally:
        bus.close()
    log.info("%s stopped", name)
    return 0
