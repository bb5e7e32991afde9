"""Recorder fault benchmark: the disk fills up for ``--full-s`` (default 30 s) in the middle of a
recording, and retention over a simulated hour.

Disk full (real processes: a router, the recorder, this publisher; needs the privilege to
mount a small tmpfs for the recordings): traffic at ``--rate-hz``, each message with its index
in its header stamp; after ``--before-s`` a filler file takes all the space, after ``--full-s``
it is deleted, ``--after-s`` later the recorder is stopped and its files read back. Reported
per variant (``min_free_mb`` 0: the writes fail with ENOSPC; > 0: the free-space check stops
writing first): how long until Health said "error" and until it recovered, published,
recorded, dropped (the recorder's own counters in the file) and whether every message is
accounted for, recorded after the disk had room again, and whether every file reads back.

Retention (no processes, a fake clock): an hour of scans through the writer with
``keep_total_mb``; the folder's largest size against the cap, files deleted, MB written.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode, encode
from shared.mcaplog import RECORDER_METADATA, LogContents, read_log
from shared.msgs import Health
from shared.sample_traffic import scan

KEY = keys.scan("faults")
STAMP0 = 1 << 40


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--full-s", type=float, default=30.0, help="how long the disk stays full")
    p.add_argument("--before-s", type=float, default=10.0, help="recording before the disk fills")
    p.add_argument("--after-s", type=float, default=10.0, help="recording after it has room again")
    p.add_argument("--rate-hz", type=float, default=200.0, help="scans per second")
    p.add_argument(
        "--tmpfs-mb", type=int, default=64, help="size of the tmpfs the recorder writes to"
    )
    p.add_argument(
        "--retention-hours", type=float, default=1.0, help="simulated recording for retention"
    )
    p.add_argument(
        "--retention-rate-hz", type=float, default=10.0, help="scans per simulated second"
    )
    p.add_argument(
        "--keep-total-mb", type=float, default=32.0, help="retention cap of the simulated recording"
    )
    p.add_argument("--skip-disk-full", action="store_true", help="only the retention part")


def _log(msg: str) -> None:
    print(f"bench recorder-faults: {msg}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> dict:
    out: dict = {"retention": retention(args)}
    if not args.skip_disk_full:
        out["disk_full"] = [disk_full(args, mf) for mf in (0.0, 4.0)]
    return out


# -- disk full ----------------------------------------------------------------------------------
def disk_full(args: argparse.Namespace, min_free_mb: float) -> dict:
    root = Path(tempfile.mkdtemp(prefix="liftnav-bench-full-"))
    mnt = root / "mnt"
    mnt.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={args.tmpfs_mb}m", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        shutil.rmtree(root, ignore_errors=True)
        return {"min_free_mb": min_free_mb, "skipped": f"cannot mount a tmpfs: {r.stderr.strip()}"}
    try:
        return _disk_full_on(args, mnt, root, min_free_mb)
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)
        shutil.rmtree(root, ignore_errors=True)


def _disk_full_on(args: argparse.Namespace, mnt: Path, root: Path, min_free_mb: float) -> dict:
    from services.recorder.bench.run import _wait_recorder
    from shared.net import free_endpoint

    repo = Path(__file__).resolve().parents[3]
    endpoint = free_endpoint()
    rec_dir = mnt / "rec"
    cfg = root / "recorder.yaml"
    cfg.write_text(
        f"output_dir: {rec_dir}\nkey_expr: liftnav/**\n"
        f"min_free_mb: {min_free_mb}\nchunk_size_bytes: 65536\n"
        f"keep_total_mb: 0\nstats_period_s: 1.0\n"
    )
    router = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "router", "--endpoint", endpoint],
        cwd=repo,
        stderr=subprocess.DEVNULL,
    )
    rec = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.recorder",
            "--config",
            str(cfg),
            "--robot",
            "bench",
            "--endpoint",
            endpoint,
        ],
        cwd=repo,
        stderr=subprocess.DEVNULL,
    )
    health: list[tuple[float, Health]] = []
    try:
        bus = ZenohBus.connect(endpoint, wait_s=20)
        try:
            bus.subscribe(
                keys.health("recorder", "bench"),
                lambda k, p: health.append((time.monotonic(), decode(p, Health, k))),
            )
            _wait_recorder(bus)
            pub = _Publisher(bus, args.rate_hz)
            pub.start()
            marks = _fill_and_free(args, mnt, pub)
            pub.stop()
            _wait_received(health, pub.sent)
        finally:
            bus.close()
        rec.terminate()
        rec.wait(120)
    finally:
        for p in (rec, router):
            if p.poll() is None:
                p.kill()
                p.wait()
    return _disk_full_report(min_free_mb, rec_dir, pub.sent, health, marks)


class _Publisher:
    """Scans at a steady rate on one key, message i with header stamp STAMP0 + i."""

    def __init__(self, bus: ZenohBus, rate_hz: float) -> None:
        self.bus, self.period = bus, 1.0 / rate_hz
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._payloads = [scan(np.random.default_rng(i), 0, "faults", beams=541) for i in range(16)]

    def _run(self) -> None:
        import msgspec

        t0 = time.perf_counter()
        while not self._stop.is_set():
            m = self._payloads[self.sent % 16]
            self.bus.publish(
                KEY,
                encode(
                    msgspec.structs.replace(
                        m, header=msgspec.structs.replace(m.header, stamp_ns=STAMP0 + self.sent)
                    )
                ),
            )
            self.sent += 1
            delay = t0 + self.sent * self.period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def _fill_and_free(args: argparse.Namespace, mnt: Path, pub: _Publisher) -> dict:
    time.sleep(args.before_s)
    _log(f"filling the disk for {args.full_s:.0f} s")
    filler = mnt / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(bytes(1 << 20))
        except OSError:
            pass
    t_full, sent_at_full = time.monotonic(), pub.sent
    time.sleep(args.full_s)
    filler.unlink()
    t_free, sent_at_free = time.monotonic(), pub.sent
    _log("the disk has room again")
    time.sleep(args.after_s)
    return {
        "full": t_full,
        "free": t_free,
        "sent_at_full": sent_at_full,
        "sent_at_free": sent_at_free,
    }


def _wait_received(health: list, sent: int, timeout_s: float = 30.0) -> None:
    """Until the recorder's Health says it received all ``sent`` (nothing in flight when it
    stops)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if health and health[-1][1].msgs_in.get(KEY, 0) >= sent:
            return
        time.sleep(0.2)


def _disk_full_report(
    min_free_mb: float, rec_dir: Path, sent: int, health: list, marks: dict
) -> dict:
    from services.recorder.bench.run import _ranges

    contents = LogContents()
    stamps = [
        m.publish_time_ns - STAMP0 for m in read_log(rec_dir, contents=contents) if m.key == KEY
    ]
    meta = next((md for name, md in reversed(contents.metadata) if name == RECORDER_METADATA), {})
    dropped = json.loads(meta.get("dropped_by_key", "{}")).get(KEY, 0)
    error_at = next((t for t, h in health if t >= marks["full"] - 1 and h.status == "error"), None)
    back_at = next((t for t, h in health if t >= marks["free"] and h.status != "error"), None)
    missing = sorted(set(range(sent)) - set(stamps))
    return {
        "min_free_mb": min_free_mb,
        "health_error_after_full_s": round(error_at - marks["full"], 2) if error_at else None,
        "health_recovered_after_free_s": round(back_at - marks["free"], 2) if back_at else None,
        "published": sent,
        "recorded": len(stamps),
        "recorded_unique": len(set(stamps)),
        "dropped": dropped,
        "accounted": len(set(stamps)) == len(stamps) and len(stamps) + dropped == sent,
        "published_while_full": marks["sent_at_free"] - marks["sent_at_full"],
        "missing_ranges": _ranges(missing)[:5],
        "resumed": any(s >= marks["sent_at_free"] for s in stamps),
        "files": len(contents.files),
        "files_read_back": not contents.corrupt,
        "write_errors": int(meta.get("write_errors", 0)),
    }


# -- retention over a simulated hour -------------------------------------------------------------
def retention(args: argparse.Namespace) -> dict:
    from services.recorder.config import RecorderConfig
    from services.recorder.writer import RecorderWriter, SampleQueue

    folder = Path(tempfile.mkdtemp(prefix="liftnav-bench-retention-"))
    clock = {"wall": 1_800_000_000_000_000_000, "mono": 0.0}
    cfg = RecorderConfig(
        output_dir=str(folder),
        keep_total_mb=args.keep_total_mb,
        rotate_size_mb=args.keep_total_mb / 8,
        rotate_duration_s=600.0,
        compression="none",
    )
    q = SampleQueue(10**6, 10**10)
    w = RecorderWriter(
        cfg, q, wall_ns=lambda: clock["wall"], mono=lambda: clock["mono"], free=lambda p: 10**12
    )
    payload = encode(scan(np.random.default_rng(0), 1, "r1"))
    per_s = int(args.retention_rate_hz)
    seconds = int(args.retention_hours * 3600)
    largest = 0
    _log(f"retention: {args.retention_hours:g} simulated hour(s), cap {args.keep_total_mb:g} MB")
    try:
        for _ in range(seconds):
            for _ in range(per_s):
                q.offer(KEY, payload, clock["wall"])
            w.write_batch(q.take(10**6))
            clock["wall"] += 1_000_000_000
            clock["mono"] += 1.0
            w.tick()
            largest = max(largest, sum(p.stat().st_size for p in folder.iterdir()))
        w.close()
        kept = sum(1 for _ in read_log(folder))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {
        "simulated_hours": args.retention_hours,
        "written_mb": round(len(payload) * per_s * seconds / 1e6, 1),
        "keep_total_mb": args.keep_total_mb,
        "folder_max_mb": round(largest / 1e6, 2),
        "under_cap": largest <= args.keep_total_mb * 1e6,
        "files_deleted": len(w.deleted),
        "messages_kept": kept,
    }
