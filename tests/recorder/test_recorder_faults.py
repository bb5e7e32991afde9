"""The recorder against a failing disk (issue 16): a full device (/dev/full, and a real tmpfs
filled up and emptied again when the test may mount one), an unwritable folder, low free space,
retention over a simulated hour, counters in the file as it goes, fsync per chunk. In every
case each sample is written or counted as dropped, per key, exactly."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from services.recorder.config import RecorderConfig
from services.recorder.node import RecorderNode
from services.recorder.writer import RecorderWriter, SampleQueue
from shared import keys, mcaplog
from shared.bus import InMemoryBus
from shared.codec import encode
from shared.mcaplog import RECORDER_METADATA, LogContents, read_log
from shared.msgs import Header, Odometry
from shared.sample_traffic import scan

ODOM = keys.odom("r1")
T0 = 1_800_000_000_000_000_000  # a fixed wall clock: file names are known in advance


def _odom(i: int) -> bytes:
    return encode(Odometry(header=Header(stamp_ns=i + 1)))


def _wait(pred, timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


def _node(out_dir, **cfg):
    bus = InMemoryBus()
    conf = RecorderConfig(output_dir=str(out_dir), key_expr=ODOM, flush_interval_s=0.05, **cfg)
    rec = RecorderNode(bus, conf, "r1", wall_ns=lambda: T0)
    rec.activate()
    return rec, bus


def _recorded(folder) -> Counter:
    return Counter(r.key for r in read_log(folder))


def test_full_device_gives_error_counts_every_drop_and_recording_resumes(tmp_path, monkeypatch):
    out = tmp_path / "rec"
    full = {"on": True}
    real_open = os.open

    def open_on_dev_full(
        path, flags, mode=0o777
    ):  # while "full", every recording lands on /dev/full
        if full["on"] and Path(path).parent == out:
            return real_open("/dev/full", os.O_WRONLY)
        return real_open(path, flags, mode)

    monkeypatch.setattr(mcaplog.os, "open", open_on_dev_full)
    rec, bus = _node(out, min_free_mb=0)
    for i in range(300):
        bus.publish(ODOM, _odom(i))
    assert _wait(lambda: (rec.tick(), rec.node.stats.status)[1] == "error")
    assert "No space left on device" in rec.node.stats.detail
    assert rec._thread.is_alive()
    assert _wait(lambda: rec.writer.snapshot["dropped"][ODOM] == 300)
    full["on"] = False  # the disk has room again
    assert _wait(lambda: (rec.tick(), rec.node.stats.status)[1] == "degraded")  # writing again
    for i in range(300, 500):
        bus.publish(ODOM, _odom(i))
    rec.close()
    dropped = rec.writer.dropped[ODOM]
    assert dropped == 300 and _recorded(out)[ODOM] == 200
    contents = LogContents()
    list(read_log(out, contents=contents))
    md = dict(contents.metadata)[RECORDER_METADATA]
    assert (
        int(md["received"]) == int(md["written"]) + int(md["dropped"])
        and int(md["dropped_disk"]) == dropped
    )


def test_unwritable_folder_counts_every_sample_as_dropped(tmp_path):
    (tmp_path / "a_file").write_text("not a folder")
    rec, bus = _node(tmp_path / "a_file" / "rec", min_free_mb=0)
    for i in range(100):
        bus.publish(ODOM, _odom(i))
    assert _wait(lambda: (rec.tick(), rec.node.stats.status)[1] == "error")
    assert "a_file" in rec.node.stats.detail
    assert _wait(lambda: rec.writer.snapshot["dropped"][ODOM] == 100)
    rec.tick()
    rec.close()
    assert rec.node.stats.msgs_in[ODOM] == 100 and rec.node.stats.dropped[ODOM] == 100
    assert rec.writer.written[ODOM] == 0


def _drive(
    w: RecorderWriter,
    q: SampleQueue,
    clock: dict,
    seconds: int,
    per_s: int,
    payload: bytes,
    key=ODOM,
    check=None,
):
    """Offer ``per_s`` samples per simulated second and step the writer as its thread would."""
    for _ in range(seconds):
        for _ in range(per_s):
            q.offer(key, payload, clock["wall"])
        w.write_batch(q.take())
        clock["wall"] += 1_000_000_000
        clock["mono"] += 1.0
        w.tick()
        if check is not None:
            check()


def _writer(tmp_path, free=lambda p: 10**12, **cfg):
    clock = {"wall": T0, "mono": 0.0}
    q = SampleQueue(100_000, 10**9)
    conf = RecorderConfig(output_dir=str(tmp_path), compression="none", **cfg)
    w = RecorderWriter(
        conf, q, wall_ns=lambda: clock["wall"], mono=lambda: clock["mono"], free=free
    )
    return w, q, clock


def test_low_free_space_stops_writing_counts_and_resumes(tmp_path):
    room = {"bytes": 10**9}
    w, q, clock = _writer(tmp_path, free=lambda p: room["bytes"], min_free_mb=50)
    _drive(w, q, clock, 5, 10, _odom(0))
    room["bytes"] = 20e6  # 20 MB left, below min_free_mb
    _drive(w, q, clock, 5, 10, _odom(1))
    assert "below min_free_mb" in w.failing and w.current_file is None
    room["bytes"] = 10**9
    _drive(w, q, clock, 5, 10, _odom(2))
    w.close()
    assert not w.failing and 35 <= w.dropped[ODOM] + 0 <= 50 + 10  # the seconds with no room
    assert (
        _recorded(tmp_path)[ODOM] + w.dropped[ODOM] == 150
        and w.written[ODOM] + w.dropped[ODOM] == 150
    )
    assert len(w.files) == 2  # closed when space ran low, a new file when it came back


def test_retention_keeps_the_folder_under_its_cap_over_a_simulated_hour(tmp_path):
    cap = 4.0
    w, q, clock = _writer(
        tmp_path,
        rotate_size_mb=1.0,
        keep_total_mb=cap,
        rotate_duration_s=120.0,
        chunk_size_bytes=64 * 1024,
    )
    payload = encode(scan(np.random.default_rng(1), 1, "r1", beams=600))  # 2.6 kB
    sizes = []

    def folder_mb():
        sizes.append(sum(p.stat().st_size for p in tmp_path.iterdir()) / 1e6)

    _drive(w, q, clock, 3600, 4, payload, check=folder_mb)
    w.close()
    folder_mb()
    written_mb = len(payload) * 14_400 / 1e6
    assert written_mb > 8 * cap and len(w.deleted) >= 6
    assert max(sizes) <= cap, f"folder reached {max(sizes):.2f} MB, cap {cap} MB"
    got = [m.log_time_ns for m in read_log(tmp_path)]
    assert (
        got == sorted(got) and got[-1] == T0 + 3599 * 1_000_000_000
    )  # the newest data is all there


def test_retention_by_age(tmp_path):
    keep_s = 600.0
    w, q, clock = _writer(tmp_path, keep_days=keep_s / 86400, rotate_duration_s=60.0)
    _drive(w, q, clock, 3600, 1, _odom(0))
    w.close()
    starts = sorted(m.log_time_ns for m in read_log(tmp_path))
    assert (clock["wall"] - starts[0]) / 1e9 <= keep_s + 60 + 10  # one file's span of slack
    assert len(w.deleted) >= 45


def test_counters_are_in_the_file_before_it_is_closed(tmp_path):
    w, q, clock = _writer(tmp_path, stats_period_s=5.0)
    _drive(w, q, clock, 20, 10, _odom(0))
    torn = tmp_path.parent / "torn.mcap"  # what a SIGKILL leaves: no close, no summary
    torn.write_bytes(w.current_file.read_bytes())
    contents = LogContents()
    n = sum(1 for _ in read_log(torn, contents=contents))
    md = dict(contents.metadata)[RECORDER_METADATA]
    assert int(md["received"]) >= 150 and int(md["written"]) >= 150 and n >= int(md["written"])
    w.close()


def test_fsync_once_per_chunk(tmp_path, monkeypatch):
    calls = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real(fd))[1])
    w, q, clock = _writer(tmp_path, fsync=True)
    _drive(w, q, clock, 10, 5, _odom(0))
    n_flushes = len(calls)
    w.close()
    assert n_flushes >= 10 and _recorded(tmp_path)[ODOM] == 50


# -- a real filesystem that fills up ------------------------------------------------------------
@pytest.fixture
def small_tmpfs(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=6m", "tmpfs", str(mnt)], capture_output=True
    )
    if r.returncode != 0:
        pytest.skip(
            f"cannot mount a tmpfs here ({r.stderr.decode().strip()}); the /dev/full test covers "
            "the full device"
        )
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(folder: Path) -> Path:
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(bytes(64 * 1024))
        except OSError:
            pass
    return filler


@pytest.mark.parametrize("min_free_mb", [0.0, 0.5], ids=["write_errors", "free_space_check"])
def test_disk_fills_up_mid_recording_then_recording_resumes(small_tmpfs, min_free_mb):
    out = small_tmpfs / "rec"
    rec, bus = _node(out, min_free_mb=min_free_mb, chunk_size_bytes=16 * 1024)
    payload = [encode(scan(np.random.default_rng(i), i + 1, "r1", beams=100)) for i in range(8)]
    sent = [0]
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            bus.publish(ODOM, payload[sent[0] % 8])
            sent[0] += 1
            time.sleep(0.002)

    th = threading.Thread(target=publish)
    th.start()
    try:
        time.sleep(0.5)
        filler = _fill(small_tmpfs)
        assert _wait(lambda: (rec.tick(), rec.node.stats.status)[1] == "error", 5)
        time.sleep(0.5)
        before = rec.writer.snapshot["dropped"][ODOM]
        filler.unlink()
        assert _wait(lambda: (rec.tick(), rec.node.stats.status)[1] == "degraded", 5)
        time.sleep(0.5)
    finally:
        stop.set()
        th.join()
    rec.close()
    contents = LogContents()
    recorded = sum(1 for r in read_log(out, contents=contents) if r.key == ODOM)
    assert before > 0 and recorded > 0 and len(rec.writer.files) >= 2
    assert recorded + rec.writer.dropped[ODOM] == sent[0]
    assert int(dict(contents.metadata)[RECORDER_METADATA]["received"]) == sent[0]
