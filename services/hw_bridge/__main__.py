"""``python -m services.hw_bridge --config deploy/params/hw_bridge.yaml --building B --sim deploy/sim/default.yaml
--robot r1 --endpoint tcp/127.0.0.1:7447``: the simulator node (SIGTERM stops it cleanly)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.sim_config import SimConfigError
from shared.building import BuildingError
from shared.bus import DEFAULT_ENDPOINT, BusError, ZenohBus


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m services.hw_bridge", description="hw_bridge: the building simulator and device bridge")
    ap.add_argument("--config", default="deploy/params/hw_bridge.yaml")
    ap.add_argument("--building", required=True, help="building.yaml to simulate")
    ap.add_argument("--sim", default="deploy/sim/default.yaml", help="simulation file")
    ap.add_argument("--robot", default="r1")
    ap.add_argument("--endpoint", default=DEFAULT_ENDPOINT)
    ap.add_argument("--seed", type=int, default=None, help="override the sim file's seed")
    ap.add_argument("--real-time-factor", type=float, default=None)
    ap.add_argument("--use-sim-time", action="store_true", help="accepted for uniformity (the sim is the clock)")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(asctime)s hw_bridge %(levelname)s %(message)s")
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_node import SimNode

    try:
        cfg = HwBridgeConfig.load(args.config)
        if args.real_time_factor is not None:
            cfg = HwBridgeConfig(**{**cfg.__dict__, "real_time_factor": args.real_time_factor})
        world = World.from_files(args.building, args.sim, args.seed, robot=args.robot)
    except (SimConfigError, BuildingError, ValueError, KeyError) as exc:
        print(f"hw_bridge: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    try:
        bus = ZenohBus.connect(args.endpoint)  # waits with backoff for the router (SIGTERM still ends it)
    except BusError as exc:
        print(f"hw_bridge: {exc}", file=sys.stderr)
        return 1
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    node = SimNode(bus, world, args.robot, cfg)
    logging.getLogger("liftnav.hw_bridge").info("simulating %s (%d floors, %d elevators, %d people) for robot %s at RTF %.2f",
                                                world.building.name, len(world.floors), len(world.cars), len(world.crowd.people),
                                                args.robot, cfg.real_time_factor)
    try:
        node.run(stop)
    finally:
        node.close()
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
