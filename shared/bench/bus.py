"""Bus benchmark: round trips, throughput and codec cost over a real router between two processes.

Starts a router and an echo process (``python -m shared.bench.bus --serve ENDPOINT``), both
zenoh clients of the router like every service, then measures from this process:
``rtt_64b_p50_us`` / ``rtt_64b_p99_us`` / ``rtt_64k_p50_us`` (publish on ping, the echo publishes
it back on pong), ``msgs_per_s_64b`` and ``scan_msgs_per_s`` (BLOCK publishers, counted by the
receiver, which decodes every scan), and ``scan_codec_us`` (encode + decode of one 1081-beam
LaserScan, in process). Targets: scan_codec_us <= 10, rtt_64b_p50_us <= 400.

``--secure``: the same over a mutual-TLS listener with user-password credentials and access
rules (``shared.security``), the open and the secured setup measured in turn twice; the
medians and ``secure_over_plain`` (target: within 1.3x).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode, encode
from shared.msgs import LaserScan
from shared.net import free_endpoint
from shared.sample_traffic import scan

PING, PONG, CTL, READY, SINK, DONE = (
    keys.bench(n) for n in ("ping", "pong", "ctl", "ready", "sink", "done")
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rtt-n", type=int, default=2000, help="round trips of 64 B")
    p.add_argument("--rtt-64k-n", type=int, default=300, help="round trips of 64 KiB")
    p.add_argument("--tput-n", type=int, default=50000, help="64 B messages for the throughput run")
    p.add_argument("--scan-n", type=int, default=10000, help="scans for the scan throughput run")
    p.add_argument("--endpoint", help="use this running router instead of starting one")
    p.add_argument(
        "--secure",
        action="store_true",
        help="also over mutual TLS with credentials and access rules, compared side by side",
    )


def _log(msg: str) -> None:
    print(f"bench bus: {msg}", file=sys.stderr, flush=True)


# -- the echo process ------------------------------------------------------------------------------
def serve(endpoint: str) -> None:
    bus = ZenohBus.connect(endpoint, wait_s=20)
    state = {"expect": 0, "n": 0, "decode": False, "bad": 0}
    lock = threading.Lock()

    def on_ping(key: str, data: bytes) -> None:
        bus.publish(PONG, data)

    def on_ctl(key: str, data: bytes) -> None:
        cmd = json.loads(data)
        if cmd.get("quit"):
            stop.set()
            return
        with lock:
            state.update(expect=int(cmd["expect"]), n=0, decode=bool(cmd["decode"]), bad=0)
        bus.publish(READY, b"1")

    def on_sink(key: str, data: bytes) -> None:
        if state["decode"]:
            decode(data, LaserScan, key)
        with lock:
            state["n"] += 1
            done = state["n"] == state["expect"]
        if done:
            bus.publish(DONE, json.dumps({"n": state["n"]}).encode())

    stop = threading.Event()
    bus.subscribe(PING, on_ping)
    bus.subscribe(CTL, on_ctl)
    bus.subscribe(SINK, on_sink)
    bus.publish(READY, b"0")
    while not stop.wait(0.2):
        bus.publish(READY, b"0") if not state["expect"] else None
    bus.close()


# -- the measuring side ----------------------------------------------------------------------------
class _Waiter:
    def __init__(self) -> None:
        self.ev = threading.Event()
        self.data = b""

    def __call__(self, key: str, data: bytes) -> None:
        self.data = data
        self.ev.set()

    def wait(self, timeout_s: float) -> bytes:
        if not self.ev.wait(timeout_s):
            raise TimeoutError("no answer from the echo process")
        self.ev.clear()
        return self.data


def _rtts(bus: ZenohBus, pong: _Waiter, size: int, n: int) -> list[float]:
    payload = os.urandom(size)
    out = []
    for i in range(n + n // 10):
        t0 = time.perf_counter()
        bus.publish(PING, payload)
        pong.wait(5.0)
        if i >= n // 10:  # the first tenth warms up
            out.append((time.perf_counter() - t0) * 1e6)
    return out


def _throughput(
    bus: ZenohBus, ready: _Waiter, done: _Waiter, payloads, n: int, decode_: bool
) -> float:
    ready.ev.clear()
    bus.publish(CTL, json.dumps({"expect": n, "decode": decode_}).encode())
    while ready.wait(5.0) != b"1":
        pass
    t0 = time.perf_counter()
    for i in range(n):
        bus.publish(SINK, payloads(i))
    done.wait(60.0)
    return n / (time.perf_counter() - t0)


def scan_codec_us(reps: int = 20000) -> float:
    """Median of 7 batches of encode + decode of one 1081-beam LaserScan [us]."""
    msg = scan(np.random.default_rng(0))
    batches = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(reps // 7):
            decode(encode(msg), LaserScan)
        batches.append((time.perf_counter() - t0) / (reps // 7) * 1e6)
    return statistics.median(batches)


def _pct(v: list[float], q: float) -> float:
    return float(np.percentile(np.array(v), q))


def _measure(args: argparse.Namespace, endpoint: str, start_router: bool, secure: dict) -> dict:
    """One setup: a router (unless given), the echo process and the measurements from here;
    ``secure``: the router's and each side's security files ({} for an open bus)."""
    from shared.cli import CliError
    from shared.security import AUTH_ENV, ROUTER_ENV

    procs: list[subprocess.Popen] = []
    repo = str(Path(__file__).resolve().parents[2])
    env = {k: v for k, v in os.environ.items() if k not in (AUTH_ENV, ROUTER_ENV)}
    try:
        if start_router:
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-m", "shared.cli", "router", "--endpoint", endpoint],
                    cwd=repo,
                    stderr=subprocess.DEVNULL,
                    env={**env, **({ROUTER_ENV: secure["router"]} if secure else {})},
                )
            )
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "shared.bench.bus", "--serve", endpoint],
                cwd=repo,
                env={**env, **({AUTH_ENV: secure["echo"]} if secure else {})},
            )
        )
        _log(f"router and echo process on {endpoint}")
        bus = ZenohBus.connect(endpoint, wait_s=20, auth_file=secure.get("driver"))
        try:
            pong, ready, done = _Waiter(), _Waiter(), _Waiter()
            bus.subscribe(PONG, pong)
            bus.subscribe(READY, ready)
            bus.subscribe(DONE, done)
            try:
                ready.wait(30.0)
            except TimeoutError:
                raise CliError("the echo process did not come up within 30 s") from None
            _log("round trips 64 B")
            r64 = _rtts(bus, pong, 64, args.rtt_n)
            _log("round trips 64 KiB")
            r64k = _rtts(bus, pong, 65536, args.rtt_64k_n)
            _log("throughput 64 B")
            small = os.urandom(64)
            tput = _throughput(bus, ready, done, lambda i: small, args.tput_n, False)
            _log("throughput scans (encoded here, decoded there)")
            rng = np.random.default_rng(1)
            scans = [scan(rng, i) for i in range(64)]
            stput = _throughput(
                bus, ready, done, lambda i: encode(scans[i % 64]), args.scan_n, True
            )
            bus.publish(CTL, b'{"quit": true}')
        finally:
            bus.close()
        return {
            "endpoint": endpoint,
            "rtt_64b_p50_us": round(_pct(r64, 50), 1),
            "rtt_64b_p99_us": round(_pct(r64, 99), 1),
            "rtt_64k_p50_us": round(_pct(r64k, 50), 1),
            "rtt_64k_p99_us": round(_pct(r64k, 99), 1),
            "msgs_per_s_64b": round(tput),
            "scan_msgs_per_s": round(stput),
            "scan_bytes": len(encode(scans[0])),
        }
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()


def _secure_files(folder: Path) -> dict:
    """Credentials, access rules and mutual-TLS certificates for the bench's two sides."""
    from shared.security import Subject, write_security

    bench = f"{keys.ROOT}/bench/*"
    subjects = [Subject(n, publishes=(bench,), subscribes=(bench,)) for n in ("echo", "driver")]
    files = write_security(folder, subjects, tls_names=("127.0.0.1",))
    return {k: str(v) for k, v in files.items()}


def run(args: argparse.Namespace) -> dict:
    """The open bus; with ``--secure`` also TLS + access rules + credentials, the two setups
    measured in turn twice (plain, secure, plain, secure) and compared by their medians."""
    if not args.secure:
        out = _measure(args, args.endpoint or free_endpoint(), not args.endpoint, {})
    else:
        import tempfile

        rounds: dict[str, list[dict]] = {"plain": [], "secure": []}
        with tempfile.TemporaryDirectory() as tmp:
            files = _secure_files(Path(tmp) / "security")
            for i in range(2):
                for setup in ("plain", "secure"):
                    _log(f"round {i + 1}/2: {setup}")
                    ep = free_endpoint()
                    if setup == "secure":
                        ep = "tls/" + ep.split("/", 1)[1]
                    rounds[setup].append(
                        _measure(args, ep, True, files if setup == "secure" else {})
                    )
        med = {
            setup: {
                k: statistics.median(r[k] for r in runs)
                for k in runs[0]
                if isinstance(runs[0][k], (int, float))
            }
            for setup, runs in rounds.items()
        }
        out = {
            **med["plain"],
            "secure": med["secure"],
            "secure_runs": rounds["secure"],
            "plain_runs": rounds["plain"],
            "secure_over_plain": {
                "rtt_64b_p50": round(
                    med["secure"]["rtt_64b_p50_us"] / med["plain"]["rtt_64b_p50_us"], 2
                ),
                "scan_throughput": round(
                    med["plain"]["scan_msgs_per_s"] / med["secure"]["scan_msgs_per_s"], 2
                ),
            },
        }
    _log("scan codec")
    codec = scan_codec_us()
    out["scan_codec_us"] = round(codec, 2)
    out["targets"] = {
        "scan_codec_us<=10": codec <= 10,
        "rtt_64b_p50_us<=400": out["rtt_64b_p50_us"] <= 400,
    }
    if args.secure:
        ratio = out["secure_over_plain"]
        out["targets"]["secure_rtt_within_1.3x"] = ratio["rtt_64b_p50"] <= 1.3
        out["targets"]["secure_scan_throughput_within_1.3x"] = ratio["scan_throughput"] <= 1.3
    out["n"] = {
        "rtt_64b": args.rtt_n,
        "rtt_64k": args.rtt_64k_n,
        "msgs_64b": args.tput_n,
        "scans": args.scan_n,
    }
    return out


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--serve":
        serve(sys.argv[2])
    else:
        sys.exit(
            "usage: python -m shared.bench.bus --serve ENDPOINT   "
            "(the benchmark itself: liftnav bench bus --json)"
        )
