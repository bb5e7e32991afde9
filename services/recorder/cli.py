"""``liftnav demo-traffic``: the interim demo. Brings up a deployment (router + recorder, real
processes under supervisord), publishes sample traffic of every message type for ``--duration-s``,
brings it down and prints ``liftnav log info`` of the recording."""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path

from shared.net import free_endpoint


def register(cli) -> None:
    p = cli.command("demo-traffic", _demo)
    p.add_argument(
        "deployment",
        nargs="?",
        default="traffic",
        help="deployment to bring up (default: traffic, router + recorder)",
    )
    p.add_argument("--duration-s", type=float, default=10.0)
    p.add_argument("--rate-hz", type=float, default=200.0, help="sample messages per second")
    p.add_argument("--endpoint", help="router endpoint (default: a free loopback port)")
    p.add_argument("--run-dir", help="run folder (default: runs/demo-traffic/)")


def publish_traffic(bus, duration_s: float, rate_hz: float, robot: str = "r1") -> int:
    """Publish mixed sample traffic (every type first) at ``rate_hz`` for ``duration_s``; returns
    the count."""
    import numpy as np

    from shared.sample_traffic import mixed_traffic

    period = 1.0 / rate_hz
    start = time.monotonic()
    n = 0
    for key, msg in itertools.islice(mixed_traffic(robot, np.random.default_rng(1)), None):
        if time.monotonic() - start >= duration_s:
            break
        bus.publish(key, msg)
        n += 1
        delay = start + n * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return n


def _demo(args: argparse.Namespace) -> int:
    from shared.bus import ZenohBus
    from shared.cli import CliError
    from shared.deploy import DeployError, down, load_deployment, resolve, up
    from shared.logtools import format_summary, summarize

    run_dir = Path(args.run_dir) if args.run_dir else Path.cwd() / "runs" / "demo-traffic"
    try:
        d = load_deployment(
            resolve(args.deployment), endpoint=args.endpoint or free_endpoint(), run_dir=run_dir
        )
    except DeployError as exc:
        raise CliError(str(exc)) from None
    rec_dir = d.run_dir / "recordings"
    before = set(rec_dir.glob("*.mcap")) if rec_dir.exists() else set()
    print(
        f"bringing up {d.name} ({', '.join(p.name for p in d.programs)}) on {d.endpoint}",
        file=sys.stderr,
    )
    try:
        states = up(d, 30.0)
        if not states or any(s != "RUNNING" for s, _ in states.values()):
            raise CliError(f"deployment did not come up: {states}; see {d.run_dir / 'logs'}")
        bus = ZenohBus.connect(d.endpoint, wait_s=10)
        try:
            time.sleep(1.0)  # let the recorder's subscription reach the router
            print(
                f"publishing sample traffic at {args.rate_hz:.0f} Hz for {args.duration_s:.0f} s",
                file=sys.stderr,
            )
            n = publish_traffic(bus, args.duration_s, args.rate_hz)
            print(f"published {n} messages", file=sys.stderr)
            time.sleep(0.5)
        finally:
            bus.close()
    finally:
        down(d)
    files = sorted(set(rec_dir.glob("*.mcap")) - before)
    if not files:
        raise CliError(f"the recorder wrote no file under {rec_dir}; see {d.run_dir / 'logs'}")
    print(f"$ liftnav log info {' '.join(map(str, files))}")
    print(format_summary(summarize(files)))
    return 0


__all__ = ["register", "publish_traffic", "tempfile"]
