"""``python -m services.recorder --config deploy/params/recorder.yaml --robot r1 --endpoint tcp/127.0.0.1:7447``"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.recorder.config import ConfigError, RecorderConfig
from services.recorder.node import RecorderNode
from shared.bus import DEFAULT_ENDPOINT, ZenohBus
from shared.clock import make_clock


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.recorder", description="record liftnav/** to rotating MCAP files")
    p.add_argument("--config", help="recorder params YAML (deploy/params/recorder.yaml)")
    p.add_argument("--robot", default="r1", help="instance id (the robot this recorder runs beside)")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="zenoh router endpoint")
    p.add_argument("--building", help="ignored (accepted like every service)")
    p.add_argument("--use-sim-time", action="store_true", help="stamp Health with liftnav/sim/clock")
    p.add_argument("--output-dir", help="override output_dir of the config")
    p.add_argument("--key-expr", help="override key_expr of the config")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s recorder %(levelname)s %(message)s", stream=sys.stderr)
    try:
        cfg = RecorderConfig.load(args.config, output_dir=args.output_dir, key_expr=args.key_expr)
    except ConfigError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = ZenohBus.connect(args.endpoint, name="recorder")
    rec = RecorderNode(bus, cfg, args.robot, make_clock(args.use_sim_time, bus))
    rec.start()
    try:
        while not stop.is_set():
            rec.tick()
            stop.wait(0.2)
    finally:
        rec.close()
        c = rec.writer.counters()
        logging.getLogger("liftnav.recorder").info("stopped: %s", ", ".join(f"{k} {v}" for k, v in c.items()))
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
