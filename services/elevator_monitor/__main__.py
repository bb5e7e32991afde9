"""``python -m services.elevator_monitor --config deploy/params/elevator_monitor.yaml --robot r1 --building B --endpoint tcp/127.0.0.1:7447``"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.elevator_monitor.config import ConfigError, MonitorConfig
from services.elevator_monitor.node import run
from shared.building import BuildingError, load_building
from shared.bus import DEFAULT_ENDPOINT, ZenohBus
from shared.clock import make_clock
from shared.keys import KeyError_, validate_id


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.elevator_monitor", description="lidar door state and barometric floor state of one robot")
    p.add_argument("--config", help="params YAML (deploy/params/elevator_monitor.yaml)")
    p.add_argument("--robot", required=True, help="robot id")
    p.add_argument("--building", required=True, help="building.yaml (door corners, floors, elevators)")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="zenoh router endpoint")
    p.add_argument("--initial-floor", help="override the config's initial_floor")
    p.add_argument("--use-sim-time", action="store_true", help="follow liftnav/sim/clock")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s elevator_monitor %(levelname)s %(message)s", stream=sys.stderr)
    try:
        validate_id("robot", args.robot)
        cfg = MonitorConfig.load(args.config)
        if args.initial_floor is not None:
            cfg = MonitorConfig(**{**cfg.__dict__, "initial_floor": args.initial_floor})
        building = load_building(args.building)
        cfg.floor_params(building.pressure_per_floor_pa)  # fails early on a bad calibration file
    except (ConfigError, KeyError_) as exc:
        print(f"elevator_monitor: error: {exc}", file=sys.stderr)
        return 2
    except BuildingError as exc:
        print(f"elevator_monitor: error: {args.building}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    if cfg.initial_floor and cfg.initial_floor not in building.floors:
        print(f"elevator_monitor: error: initial_floor {cfg.initial_floor!r} is not a floor of {args.building} ({', '.join(building.floors)})", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = ZenohBus.connect(args.endpoint, name="elevator_monitor")
    try:
        run(bus, args.robot, building, cfg, make_clock(args.use_sim_time, bus), stop)
    finally:
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
