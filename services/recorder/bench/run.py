"""Recorder benchmark: sustained 1 kHz mixed traffic (target: zero drops) and a burst of 100 k
scan-sized messages (target: all kept, or exactly what was dropped counted).

Real processes: a router, the recorder (``python -m services.recorder``) and this publisher
(BLOCK congestion control, as for every state stream). After the runs, once the recorder's
Health counts every message received (or its count has stood still for 5 s:
``recorder_received_before_stop``), the publisher's session is closed, the recorder is stopped
with SIGTERM and its MCAP files are read back; per phase: published, recorded, dropped (from the
recorder's own counters in the file) and whether published == recorded + dropped.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import msgspec
import numpy as np

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode, encode
from shared.mcaplog import RECORDER_METADATA, LogContents, read_log
from shared.msgs import Health
from shared.net import free_endpoint
from shared.sample_traffic import mixed_traffic, scan


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sustained-s", type=float, default=10.0, help="seconds of 1 kHz mixed traffic")
    p.add_argument("--rate-hz", type=float, default=1000.0)
    p.add_argument("--burst-n", type=int, default=100_000, help="scan-sized messages in the burst")
    p.add_argument("--keep", action="store_true", help="keep the recorded files (default: deleted)")
    p.add_argument(
        "--queue-max-msgs", type=int, help="override the recorder's queue bound (to provoke drops)"
    )
    p.add_argument(
        "--log-dir", help="write the router's and the recorder's stderr (RUST_LOG=warn) here"
    )


def _log(msg: str) -> None:
    print(f"bench recorder: {msg}", file=sys.stderr, flush=True)


def _wait_recorder(bus: ZenohBus, timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if bus.alive(keys.alive("recorder", "bench"), 0.5):
            time.sleep(0.5)  # its subscription has reached the router by now
            return
        time.sleep(0.2)
    raise RuntimeError("the recorder did not come up")


def _wait_received(bus: ZenohBus, expected: int, stall_s: float = 5.0) -> dict:
    """Waits until the recorder's Health counts ``expected`` messages received from the bench
    (its own Health left out), or until the count has not moved for ``stall_s``."""
    own = keys.health("recorder", "bench")
    latest = {"n": 0, "changed": time.monotonic()}

    def on_health(key: str, payload: bytes) -> None:
        n = sum(v for k, v in decode(payload, Health, key).msgs_in.items() if k != own)
        if n != latest["n"]:
            latest.update(n=n, changed=time.monotonic())

    t0 = time.monotonic()
    sub = bus.subscribe(own, on_health)
    try:
        while latest["n"] < expected and time.monotonic() - latest["changed"] < stall_s:
            time.sleep(0.1)
    finally:
        sub.close()
    return {"received": latest["n"], "after_s": round(time.monotonic() - t0, 2)}


def sustained(bus: ZenohBus, seconds: float, rate_hz: float) -> tuple[int, float]:
    """Publish mixed traffic at ``rate_hz``; returns (count, worst lag behind schedule [s])."""
    period, n, lag = 1.0 / rate_hz, 0, 0.0
    traffic = mixed_traffic("r1", np.random.default_rng(2))
    start = time.perf_counter()
    total = int(seconds * rate_hz)
    for key, msg in itertools.islice(traffic, total):
        target = start + n * period
        now = time.perf_counter()
        if target > now:
            time.sleep(target - now)
        else:
            lag = max(lag, now - target)
        bus.publish(key, msg)
        n += 1
    return n, lag


BURST_STAMP0 = 1 << 62  # burst message i carries header stamp BURST_STAMP0 + i


def _stamped(msg) -> tuple[bytearray, int]:
    """The encoded message and the offset of its 8-byte big-endian header stamp (msgpack uint64)."""
    msg = msgspec.structs.replace(
        msg, header=msgspec.structs.replace(msg.header, stamp_ns=BURST_STAMP0)
    )
    data = bytearray(encode(msg))
    at = data.find(b"\xcf" + BURST_STAMP0.to_bytes(8, "big")) + 1
    assert at > 0, "the stamp is encoded as a msgpack uint64"
    return data, at


def _log_files(folder: str | None) -> tuple:
    if not folder:
        return None, None
    os.makedirs(folder, exist_ok=True)
    return (
        open(os.path.join(folder, "router.log"), "w"),
        open(os.path.join(folder, "recorder.log"), "w"),
    )  # noqa: SIM115


def _ranges(ids: list[int]) -> list[list[int]]:
    """[3, 4, 5, 9] -> [[3, 5], [9, 9]]: where the missing messages are, compactly."""
    out: list[list[int]] = []
    for i in ids:
        if out and out[-1][1] == i - 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return out


def _start(repo: str, endpoint: str, cfg: str, logs: tuple) -> tuple:
    """The router and the recorder processes (router, recorder)."""
    env = {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "warn")}
    router = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "router", "--endpoint", endpoint],
        cwd=repo,
        env=env,
        stderr=logs[0] or subprocess.DEVNULL,
    )
    rec = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.recorder",
            "--config",
            cfg,
            "--robot",
            "bench",
            "--endpoint",
            endpoint,
        ],
        cwd=repo,
        env=env,
        stderr=logs[1],
    )
    return router, rec


def _publish(bus: ZenohBus, args: argparse.Namespace) -> dict:
    """The sustained phase, then the burst, once the recorder is up."""
    _wait_recorder(bus)
    _log(f"sustained {args.rate_hz:.0f} Hz mixed traffic for {args.sustained_s:.0f} s")
    n_sus, lag = sustained(bus, args.sustained_s, args.rate_hz)
    _log(f"burst of {args.burst_n} scans")
    rng = np.random.default_rng(3)
    payloads = [_stamped(scan(rng, 0, "burst")) for _ in range(64)]
    burst_key = keys.scan("burst")
    t0 = time.perf_counter()
    for i in range(args.burst_n):
        payload, at = payloads[i % 64]
        payload[at : at + 8] = (BURST_STAMP0 + i).to_bytes(8, "big")
        bus.publish(burst_key, bytes(payload))
    burst_pub_s = time.perf_counter() - t0
    return {
        "n_sus": n_sus,
        "lag_s": lag,
        "burst_pub_s": burst_pub_s,
        "burst_bytes": len(payloads[0][0]),
    }


def _read_back(out_dir: str) -> tuple[LogContents, Counter[str], set[int], dict]:
    """The recorded files: (contents, messages per key, burst indices seen, latest recorder
    metadata)."""
    contents = LogContents()
    per_key: Counter[str] = Counter()
    burst_seen: set[int] = set()
    for m in read_log(out_dir, contents=contents):
        per_key[m.key] += 1
        if m.key == keys.scan("burst"):
            burst_seen.add(m.publish_time_ns - BURST_STAMP0)
    meta = next((md for name, md in reversed(contents.metadata) if name == RECORDER_METADATA), {})
    return contents, per_key, burst_seen, meta


def run(args: argparse.Namespace) -> dict:
    repo = str(Path(__file__).resolve().parents[3])
    endpoint = free_endpoint()
    out_dir = tempfile.mkdtemp(prefix="liftnav-bench-rec-")
    cfg = os.path.join(out_dir, "recorder.yaml")
    with open(cfg, "w") as f:
        f.write(f"output_dir: {out_dir}\n")
        if args.queue_max_msgs:
            f.write(f"queue_max_msgs: {args.queue_max_msgs}\n")
    router, rec = _start(repo, endpoint, cfg, _log_files(args.log_dir))
    try:
        # ``bus`` stays referenced until the recorder has stopped: once the closed session's
        # object is freed, what it still had queued for the router is lost (most of the burst).
        bus = ZenohBus.connect(endpoint, wait_s=20)
        try:
            pub = _publish(bus, args)
            # the publisher's session and the recorder stop only once the recorder has heard
            # everything (or heard nothing more for a while): closing either earlier loses what
            # is still in flight, which is the shutdown's loss, not the recorder's
            caught_up = _wait_received(bus, pub["n_sus"] + args.burst_n)
        finally:
            bus.close()
        t_stop = time.perf_counter()
        rec.send_signal(signal.SIGTERM)
        rec.wait(120)
        drain_s = time.perf_counter() - t_stop
    finally:
        for p in (rec, router):
            if p.poll() is None:
                p.kill()
                p.wait()
    contents, per_key, burst_seen, meta = _read_back(out_dir)
    dropped = json.loads(meta.get("dropped_by_key", "{}"))
    burst_key = keys.scan("burst")
    rec_burst = per_key[burst_key]
    rec_sus = sum(per_key.values()) - rec_burst - per_key[keys.health("recorder", "bench")]
    drop_burst = int(dropped.get(burst_key, 0))
    drop_sus = sum(int(v) for k, v in dropped.items() if k != burst_key)
    mcap_mb = round(sum(os.path.getsize(f) for f in contents.files) / 1e6, 1)
    if not args.keep:
        shutil.rmtree(out_dir, ignore_errors=True)
    return {
        "sustained_rate_hz": args.rate_hz,
        "sustained_published": pub["n_sus"],
        "sustained_recorded": rec_sus,
        "sustained_dropped": drop_sus,
        "sustained_publisher_max_lag_ms": round(pub["lag_s"] * 1e3, 2),
        "burst_published": args.burst_n,
        "burst_recorded": rec_burst,
        "burst_dropped": drop_burst,
        "burst_accounted": rec_burst + drop_burst == args.burst_n,
        "burst_publish_msgs_per_s": round(args.burst_n / pub["burst_pub_s"]),
        "burst_bytes_per_msg": pub["burst_bytes"],
        "burst_missing_ranges": _ranges(sorted(set(range(args.burst_n)) - burst_seen))[:10],
        "recorder_received_before_stop": caught_up["received"],
        "recorder_caught_up_after_s": caught_up["after_s"],
        "recorder_drain_after_stop_s": round(drain_s, 2),
        "recorder_queue_high_water": int(meta.get("queue_high_water", 0)),
        "mcap_files": len(contents.files),
        "mcap_mb": mcap_mb,
        "mcap_dir": out_dir if args.keep else "",
        "targets": {
            "sustained_zero_drops": drop_sus == 0 and rec_sus == pub["n_sus"],
            "burst_all_kept_or_counted": rec_burst + drop_burst == args.burst_n,
        },
    }
