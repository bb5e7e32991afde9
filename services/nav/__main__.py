"""``python -m services.nav --config deploy/params/nav.yaml --robot r1 --building B --endpoint tcp/127.0.0.1:7447 [--use-sim-time]``"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import sys
import threading

from services.nav.config import ConfigError, load_config
from services.nav.node import NavNode
from shared.building import BuildingError, load_building
from shared.bus import DEFAULT_ENDPOINT, ZenohBus
from shared.clock import make_clock
from shared.node import run_periodic


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.nav", description="navigation: AMCL, layered costmaps, Dijkstra, TEB")
    p.add_argument("--config", help="nav params YAML (deploy/params/nav.yaml); default: built-in defaults")
    p.add_argument("--robot", default="r1", help="robot id used in key expressions (default r1)")
    p.add_argument("--building", help="building.yaml (door zones, locations, floor transforms)")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help=f"zenoh router endpoint (default {DEFAULT_ENDPOINT})")
    p.add_argument("--use-sim-time", action="store_true", help="follow liftnav/sim/clock instead of the wall clock")
    p.add_argument("--initial-pose", help="FLOOR:LOCATION of the building file (overrides the config's initial pose)")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format=f"%(asctime)s nav[{args.robot}] %(levelname)s %(message)s")
    try:
        cfg = load_config(args.config)
        if args.initial_pose:
            floor, _, loc = args.initial_pose.partition(":")
            if not floor or not loc:
                raise ConfigError(f"--initial-pose {args.initial_pose!r}: give FLOOR:LOCATION, e.g. 3:200")
            cfg = dataclasses.replace(cfg, initial_floor=floor, initial_location=loc)
        building = load_building(args.building) if args.building else None
        if building is not None and cfg.initial_location:
            if cfg.initial_location not in building.floor(cfg.initial_floor).locations:
                raise ConfigError(f"initial pose {cfg.initial_floor}:{cfg.initial_location}: no such location in {args.building}")
    except (ConfigError, BuildingError, KeyError) as exc:
        print(f"nav: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = ZenohBus.connect(args.endpoint, name="nav")
    try:
        node = NavNode(bus, cfg, args.robot, building, make_clock(args.use_sim_time, bus))
        node.start()
        logging.getLogger("liftnav.nav").info("nav up (robot %s, router %s%s)", args.robot, args.endpoint, ", sim time" if args.use_sim_time else "")
        try:
            run_periodic(1.0 / cfg.controller.control_rate_hz, node.tick, stop, node.node.stats)
        finally:
            node.close()
    finally:
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
