"""Recorder core, queue, writer and node (InMemoryBus; no processes)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from services.recorder.config import RecorderConfig
from services.recorder.core import RotationPolicy, classify
from services.recorder.node import RecorderNode
from services.recorder.writer import RecorderWriter, SampleQueue
from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode, encode
from shared.config import ConfigError, load_config
from shared.mcaplog import RECORDER_METADATA, LogContents, read_log
from shared.msgs import Header, Health, LaserScan, Odometry
from shared.sample_traffic import mixed_traffic


def test_classify_gives_tag_and_stamp_or_an_error():
    ok = classify(encode(Odometry(header=Header(stamp_ns=42))))
    assert (ok.tag, ok.stamp_ns, ok.error) == ("Odometry/1", 42, "")
    assert classify(b"\x00\x01garbage").tag == ""
    wrong_version = classify(encode(Odometry()).replace(b"Odometry/1", b"Odometry/9"))
    assert wrong_version.tag == "" and "Odometry/9" in wrong_version.error
    bad_field = encode(LaserScan(header=Header(stamp_ns=7))).replace(b"<f4", b"|O8")
    c = classify(bad_field)
    assert c.tag == "" and c.stamp_ns == 7 and c.error


def test_rotation_policy():
    p = RotationPolicy(max_bytes=1000, max_duration_ns=10)
    assert not p.due(999, 0, 9)
    assert p.due(1000, 0, 0)
    assert p.due(0, 0, 10)


def test_queue_never_blocks_and_counts_drops_exactly():
    q = SampleQueue(max_msgs=5, max_bytes=10_000)
    results = [q.offer("k/a" if i % 2 else "k/b", b"x" * 10, i) for i in range(12)]
    assert results.count(True) == 5
    assert sum(q.dropped.values()) == 7 and q.dropped["k/a"] + q.dropped["k/b"] == 7
    assert sum(q.received.values()) == 12
    assert len(q.take()) == 5
    q2 = SampleQueue(max_msgs=100, max_bytes=25)
    assert [q2.offer("k", b"x" * 10, 0) for _ in range(3)] == [True, True, False]


def _cfg(tmp_path, **kw):
    return RecorderConfig(output_dir=str(tmp_path), **kw)


def test_writer_rotates_by_size_and_duration(tmp_path):
    q = SampleQueue(10_000, 100_000_000)
    w = RecorderWriter(_cfg(tmp_path / "size", rotate_size_mb=0.02, chunk_size_bytes=1024), q)
    payload = encode(LaserScan(ranges=np.random.default_rng(0).random(1000, np.float32)))
    for i in range(30):
        w.write_batch([("liftnav/r1/sensor/scan", payload, i)])
        w.tick(force=True)
    w.close()
    assert len(w.files) >= 5
    assert sum(1 for _ in read_log(tmp_path / "size")) == 30
    t = [0]
    w2 = RecorderWriter(_cfg(tmp_path / "dur", rotate_duration_s=1.0), q, wall_ns=lambda: t[0])
    for i in range(5):
        w2.write_batch([("liftnav/r1/sensor/odom", encode(Odometry()), i)])
        t[0] += 600_000_000
        w2.tick(force=True)
    w2.close()
    assert len(w2.files) == 3  # 0.6 s per message, rotate at 1 s: files of 2, 2, 1 messages


def test_config_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match="compression"):
        RecorderConfig(compression="gzip")
    p = tmp_path / "r.yaml"
    p.write_text("output_dir: x\nrotate_size: 5\n")
    with pytest.raises(ConfigError, match="r.yaml: rotate_size: unknown field .fix: use one of"):
        load_config(RecorderConfig, p)
    p.write_text("flush_interval_s: soon\n")
    with pytest.raises(ConfigError, match="flush_interval_s: must be a finite number, got 'soon'"):
        load_config(RecorderConfig, p)
    cfg = load_config(RecorderConfig, "deploy/params/recorder.yaml", {"output_dir": str(tmp_path)})
    assert cfg.output_dir == str(tmp_path)


def test_node_records_everything_and_reports_health(tmp_path):
    net = InMemoryBus.Network()
    bus, pub = InMemoryBus(net), InMemoryBus(net)
    healths = []
    pub.subscribe(keys.health("recorder", "r1"), lambda k, p: healths.append(decode(p, Health, k)))
    rec = RecorderNode(bus, _cfg(tmp_path, flush_interval_s=0.05), "r1")
    rec.activate()
    assert pub.alive(keys.alive_all()) == ["liftnav/alive/recorder/r1"]
    sent = []
    for key, msg in __import__("itertools").islice(mixed_traffic("r1"), 300):
        pub.publish(key, msg)
        sent.append((key, msg))
    pub.publish("liftnav/r1/sensor/scan", b"\xc1not msgpack")
    deadline = time.monotonic() + 10
    while sum(rec.writer.written.values()) < 301 and time.monotonic() < deadline:
        time.sleep(0.02)
    rec.tick()
    rec.close()
    h = healths[-1]
    assert h.decode_errors == {"liftnav/r1/sensor/scan": 1}
    assert sum(h.msgs_in.values()) == 301 and sum(h.msgs_out.values()) == 301 and h.dropped == {}
    contents = LogContents()
    got = [
        r
        for r in read_log(tmp_path, contents=contents)
        if not r.key.startswith("liftnav/health/recorder")
    ]
    assert [r.key for r in got] == [k for k, _ in sent] + ["liftnav/r1/sensor/scan"]
    for (_, m), r in zip(sent, got, strict=False):
        assert (
            decode(r.data, type(m)) == m
            and r.publish_time_ns == m.header.stamp_ns
            and r.log_time_ns > 0
        )
    assert got[-1].tag == ""
    md = dict(contents.metadata)[RECORDER_METADATA]
    assert md["dropped"] == "0" and md["undecodable"] == "1"


def test_node_counts_drops_when_the_writer_falls_behind(tmp_path):
    bus = InMemoryBus()
    rec = RecorderNode(bus, _cfg(tmp_path, queue_max_msgs=50), "r1")
    gate = threading.Event()
    real = rec.writer.write_batch
    rec.writer.write_batch = lambda b: (gate.wait(), real(b))  # a stalled disk
    rec.activate()
    for i in range(500):
        bus.publish(keys.odom("r1"), Odometry(header=Header(stamp_ns=i)))
    gate.set()
    rec.tick()
    st = rec.node.stats
    rec.close()
    dropped = rec.queue.dropped[keys.odom("r1")]  # the recorder's own Health may be dropped too
    recorded = sum(1 for r in read_log(tmp_path) if r.key == keys.odom("r1"))
    assert dropped > 0 and recorded + dropped == 500
    assert st.dropped[keys.odom("r1")] == dropped and st.status == "degraded"
