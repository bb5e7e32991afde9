"""``python -m services.map_mux --config deploy/params/map_mux.yaml --building B --endpoint tcp/127.0.0.1:7447``"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.map_mux.config import ConfigError, MapMuxConfig
from services.map_mux.node import run
from shared.building import BuildingError
from shared.bus import DEFAULT_ENDPOINT, ZenohBus
from shared.clock import make_clock


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.map_mux", description="serve every floor's map to every robot of a building")
    p.add_argument("--config", help="map_mux params YAML (deploy/params/map_mux.yaml)")
    p.add_argument("--building", required=True, help="building.yaml")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="zenoh router endpoint")
    p.add_argument("--robot", help="ignored: map_mux serves every robot (accepted like every service)")
    p.add_argument("--use-sim-time", action="store_true", help="stamp messages with liftnav/sim/clock")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s map_mux %(levelname)s %(message)s", stream=sys.stderr)
    try:
        cfg = MapMuxConfig.load(args.config)
    except ConfigError as exc:
        print(f"map_mux: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = ZenohBus.connect(args.endpoint, name="map_mux")
    try:
        run(bus, args.building, cfg, stop, make_clock(args.use_sim_time, bus))
    except BuildingError as exc:
        print(f"map_mux: error: {args.building}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    finally:
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
