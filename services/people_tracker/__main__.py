"""``python -m services.people_tracker --config deploy/params/people_tracker.yaml --robot r1 --building B --endpoint tcp/127.0.0.1:7447``"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.people_tracker.config import ConfigError, PeopleTrackerConfig
from services.people_tracker.node import PeopleTrackerNode
from services.people_tracker.weights import WeightsError
from shared.building import BuildingError, load_building
from shared.bus import DEFAULT_ENDPOINT, ZenohBus
from shared.clock import make_clock
from shared.keys import KeyError_, validate_id


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.people_tracker", description="detect and track people (camera YOLOv3-tiny + lidar legs)")
    p.add_argument("--config", help="people_tracker params YAML (deploy/params/people_tracker.yaml)")
    p.add_argument("--robot", required=True, help="robot id")
    p.add_argument("--building", help="building.yaml (car polygons; static map until map_mux serves one)")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="zenoh router endpoint")
    p.add_argument("--use-sim-time", action="store_true", help="stamp health with liftnav/sim/clock")
    p.add_argument("--no-camera", action="store_true", help="lidar legs only (overrides camera_enabled)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s people_tracker %(levelname)s %(message)s", stream=sys.stderr)
    try:
        validate_id("robot", args.robot)
        cfg = PeopleTrackerConfig.load(args.config, **({"camera_enabled": False} if args.no_camera else {}))
        building = load_building(args.building) if args.building else None
    except (ConfigError, KeyError_) as exc:
        print(f"people_tracker: error: {exc}", file=sys.stderr)
        return 2
    except BuildingError as exc:
        print(f"people_tracker: error: {args.building}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = ZenohBus.connect(args.endpoint, name="people_tracker")
    try:
        node = PeopleTrackerNode(bus, args.robot, cfg, building, make_clock(args.use_sim_time, bus))
    except WeightsError as exc:
        print(f"people_tracker: error: {exc}", file=sys.stderr)
        bus.close()
        return 2
    node.start()
    try:
        while not stop.is_set():
            node.node.tick()
            stop.wait(0.2)
    finally:
        node.close()
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
