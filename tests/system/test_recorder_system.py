"""The recorder as a real process over a real router: 1000 mixed messages round trip, SIGKILL
mid-recording, malformed payloads, exact drop accounting, and replay timing."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode, encode
from shared.mcaplog import RECORDER_METADATA, LogContents, McapLogWriter, read_log
from shared.msgs import Header, Health, Odometry, Pose2D
from shared.net import wait_until
from shared.sample_traffic import mixed_traffic, scan
from tests.conftest import REPO

pytestmark = pytest.mark.system
OWN = keys.health("recorder", "r1")


def _start_recorder(router, out_dir, **cfg):
    conf = out_dir / "recorder.yaml"
    conf.write_text(
        "".join(
            f"{k}: {v}\n"
            for k, v in {"output_dir": str(out_dir), "flush_interval_s": 0.1, **cfg}.items()
        )
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.recorder",
            "--config",
            str(conf),
            "--robot",
            "r1",
            "--endpoint",
            router,
        ],
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    bus = ZenohBus.connect(router, wait_s=10)
    assert wait_until(lambda: bus.alive(keys.alive("recorder", "r1"), 0.5), 30), (
        "recorder did not come up"
    )
    time.sleep(0.3)
    return proc, bus


def _stop(proc):
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 0


def test_round_trip_of_1000_mixed_messages(router, tmp_path):
    proc, bus = _start_recorder(router, tmp_path)
    try:
        sent = list(itertools.islice(mixed_traffic("r1", np.random.default_rng(5)), 1000))
        for key, msg in sent:
            bus.publish(key, msg)
        time.sleep(0.5)
    finally:
        bus.close()
        _stop(proc)
    contents = LogContents()
    got = [r for r in read_log(tmp_path, contents=contents) if r.key != OWN]
    assert contents.truncated == []
    assert len(got) == 1000
    for (key, msg), rec in zip(sent, got, strict=True):
        assert rec.key == key and rec.tag == msg.__struct_config__.tag
        assert decode(rec.data, type(msg), key) == msg
        assert rec.publish_time_ns == msg.header.stamp_ns
    times = [r.log_time_ns for r in got]
    assert (
        times == sorted(times) and times[0] >= sent[0][1].header.stamp_ns
    )  # receive time, after the stamp
    md = dict(contents.metadata)[RECORDER_METADATA]
    assert md["dropped"] == "0" and int(md["written"]) == int(md["received"])


def test_sigkill_mid_recording_loses_at_most_the_last_chunk(router, tmp_path):
    proc, bus = _start_recorder(router, tmp_path)
    sent: list[tuple[float, Odometry]] = []
    stop = threading.Event()

    def publish():
        i = 0
        while not stop.is_set():
            m = Odometry(header=Header(stamp_ns=i), pose=Pose2D(float(i), 0, 0))
            bus.publish(keys.odom("r1"), m)
            sent.append((time.monotonic(), m))
            i += 1
            time.sleep(0.002)

    th = threading.Thread(target=publish)
    th.start()
    time.sleep(2.0)
    killed_at = time.monotonic()
    proc.kill()  # SIGKILL: no chance to finish the file
    proc.wait(10)
    stop.set()
    th.join()
    bus.close()
    contents = LogContents()
    got = [r for r in read_log(tmp_path, contents=contents) if r.key == keys.odom("r1")]
    assert len(contents.files) == 1 and contents.truncated == contents.files  # no footer: torn file
    assert [decode(r.data, Odometry).pose.x for r in got] == [
        float(i) for i in range(len(got))
    ]  # an exact prefix
    before = sum(1 for t, _ in sent if t < killed_at - 1.0)
    assert len(got) >= before, f"lost more than the last second: {len(got)} of {before}"


def test_malformed_payloads_are_recorded_raw_and_counted(router, tmp_path):
    proc, bus = _start_recorder(router, tmp_path)
    healths: list[Health] = []
    bus.subscribe(OWN, lambda k, p: healths.append(decode(p, Health, k)))
    try:
        valid = encode(scan(np.random.default_rng(0)))
        bad = [
            os.urandom(64),
            valid[:100],
            b"\x93\x01\x02",
            encode(Odometry()).replace(b"Odometry/1", b"Odometry/7"),
        ]
        for p in bad:
            bus.publish(keys.scan("r1"), p)
        bus.publish(keys.scan("r1"), valid)
        assert wait_until(
            lambda: healths and sum(healths[-1].decode_errors.values()) == len(bad), 10
        )
        assert proc.poll() is None
    finally:
        bus.close()
        _stop(proc)
    recs = [r for r in read_log(tmp_path) if r.key == keys.scan("r1")]
    assert [r.data for r in recs] == bad + [valid]
    assert [r.tag for r in recs] == [""] * len(bad) + ["LaserScan/1"]


def test_burst_beyond_the_queue_counts_exactly_what_it_dropped(router, tmp_path):
    proc, bus = _start_recorder(router, tmp_path, queue_max_msgs=100)
    n = 5000
    payloads = [encode(scan(np.random.default_rng(i), i)) for i in range(16)]
    try:
        for i in range(n):
            bus.publish(keys.scan("r1"), payloads[i % 16])
        time.sleep(0.5)
    finally:
        bus.close()
        _stop(proc)
    contents = LogContents()
    recorded = sum(1 for r in read_log(tmp_path, contents=contents) if r.key == keys.scan("r1"))
    md = dict(contents.metadata)[RECORDER_METADATA]
    dropped = json.loads(md["dropped_by_key"]).get(keys.scan("r1"), 0)
    assert recorded + dropped == n
    assert int(md["received"]) == int(md["written"]) + int(md["dropped"])


def _replay_timing_errors_ms(router, tmp_path) -> tuple[np.ndarray, str]:
    """Replay 151 odometry messages 2-30 ms apart through a real router; per-message error [ms]."""
    rng = np.random.default_rng(3)
    gaps_ms = rng.uniform(2.0, 30.0, 150)
    log_ns = 1_000_000_000_000 + np.concatenate([[0], np.cumsum(gaps_ms * 1e6)]).astype(np.int64)
    w = McapLogWriter(tmp_path / "in.mcap")
    for i, t in enumerate(log_ns):
        m = Odometry(header=Header(stamp_ns=int(t)), pose=Pose2D(float(i), 0, 0))
        w.write(keys.odom("r1"), encode(m), int(t), int(t), "Odometry/1")
    w.close()
    bus = ZenohBus.connect(router, wait_s=10)
    arrivals: list[tuple[float, float]] = []
    clocks = []
    bus.subscribe(
        keys.odom("r2"),
        lambda k, p: arrivals.append((time.perf_counter(), decode(p, Odometry).pose.x)),
    )
    bus.subscribe(keys.sim_clock(), lambda k, p: clocks.append(p))
    try:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "shared.cli",
                "log",
                "replay",
                str(tmp_path / "in.mcap"),
                "--endpoint",
                router,
                "--remap",
                "liftnav/r1=liftnav/r2",
                "--realtime",
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 0, r.stderr
        assert wait_until(lambda: len(arrivals) == len(log_ns), 5)
    finally:
        bus.close()
    assert [x for _, x in arrivals] == [float(i) for i in range(len(log_ns))]
    # Timing error of each message against the log's schedule (arrival - first arrival vs log
    # time - first log time), after removing the constant transport delay (the median).
    t_arr = np.array([t for t, _ in arrivals])
    sched = (t_arr - t_arr[0]) * 1e3 - (log_ns - log_ns[0]) / 1e6
    err_ms = np.abs(sched - np.median(sched))
    gap_err_ms = np.abs(np.diff(t_arr) * 1e3 - gaps_ms)
    assert len(clocks) >= 50  # the log's clock at 50 Hz over ~2.4 s
    note = (
        f"p50 {np.median(err_ms):.2f} ms, p95 {np.percentile(err_ms, 95):.2f} ms "
        f"(gap error p95 {np.percentile(gap_err_ms, 95):.2f} ms); {r.stdout.strip()}"
    )
    return err_ms, note


def test_replay_reproduces_inter_message_timing(router, tmp_path):
    """Order, remap and clock exactly; timing at the median (robust to a saturated shared
    machine)."""
    err_ms, note = _replay_timing_errors_ms(router, tmp_path)
    assert np.median(err_ms) <= 2.0, note


@pytest.mark.slow
def test_replay_timing_p95_within_5_ms(router, tmp_path):
    """The issue's target, p95 <= 5 ms: needs a machine that is not saturated by other work."""
    err_ms, note = _replay_timing_errors_ms(router, tmp_path)
    assert np.percentile(err_ms, 95) <= 5.0, note
