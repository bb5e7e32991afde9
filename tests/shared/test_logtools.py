"""log info / cat / diff / export / replay over files written here (no processes)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from shared import keys
from shared.cli import main as liftnav
from shared.codec import decode, encode
from shared.logtools import cat_lines, diff_logs, export, replay, summarize
from shared.mcaplog import LogMessage, McapLogWriter, read_log
from shared.msgs import Clock, Header, LaserScan, Odometry, Pose2D


def _log(path, n_odom=11, scan_every=2, stamp_offset=0, bad=False, last_x=None):
    w = McapLogWriter(path)
    t0 = 1_000_000_000_000
    for i in range(n_odom):
        x = float(i) if last_x is None or i < n_odom - 1 else last_x
        m = Odometry(
            header=Header(stamp_ns=t0 + i * 100_000_000 + stamp_offset), pose=Pose2D(x, 0, 0)
        )
        w.write(keys.odom("r1"), encode(m), t0 + i * 100_000_000, m.header.stamp_ns, "Odometry/1")
        if i % scan_every == 0:
            s = LaserScan(
                header=Header(stamp_ns=t0 + i * 100_000_000), ranges=np.full(4, i, np.float32)
            )
            w.write(
                keys.scan("r1"),
                encode(s),
                t0 + i * 100_000_000 + 1,
                s.header.stamp_ns,
                "LaserScan/1",
            )
    if bad:
        w.write(keys.scan("r1"), b"\xc1", t0 + n_odom * 100_000_000, 0, "")
    w.close()
    return path


def test_info_counts_rates_duration(tmp_path):
    info = summarize(_log(tmp_path / "a.mcap", bad=True))
    assert info["messages"] == 11 + 6 + 1
    assert info["duration_s"] == pytest.approx(1.1)
    ch = {c["key"]: c for c in info["channels"]}
    assert ch[keys.odom("r1")]["count"] == 11 and ch[keys.odom("r1")]["rate_hz"] == pytest.approx(
        10.0
    )
    assert ch[keys.scan("r1")]["undecodable"] == 1 and ch[keys.scan("r1")]["type"] == "LaserScan/1"


def test_cat_decodes_to_json_lines_with_key_filter(tmp_path, capsys):
    path = _log(tmp_path / "a.mcap", bad=True)
    lines = list(cat_lines(path, ["liftnav/*/sensor/scan"]))
    assert len(lines) == 7 and lines[0]["msg"]["ranges"] == [0.0] * 4
    assert lines[-1]["undecodable_bytes"] == 1 and lines[-1]["type"] is None
    assert liftnav(["log", "cat", str(path), "--keys", keys.odom("r1"), "--limit", "3"]) == 0
    out = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [o["msg"]["pose"]["x"] for o in out] == [0.0, 1.0, 2.0]


def test_diff_reports_counts_and_first_differing_message(tmp_path, capsys):
    a = _log(tmp_path / "a.mcap")
    assert diff_logs(a, _log(tmp_path / "same.mcap"))["same"]
    b = _log(tmp_path / "b.mcap", last_x=99.0, scan_every=3)
    d = diff_logs(a, b)
    per = {e["key"]: e for e in d["keys"]}
    assert not d["same"]
    assert per[keys.odom("r1")]["first_diff"]["index"] == 10
    assert per[keys.odom("r1")]["first_diff"]["b"]["msg"]["pose"]["x"] == 99.0
    assert (per[keys.scan("r1")]["count_a"], per[keys.scan("r1")]["count_b"]) == (6, 4)
    shifted = _log(tmp_path / "c.mcap", stamp_offset=5)
    assert not diff_logs(a, shifted)["same"]
    assert diff_logs(a, shifted, keys_=[keys.odom("r1")], ignore_header=True)["same"]
    assert liftnav(["log", "diff", str(a), str(b)]) == 1
    assert "differs at #10" in capsys.readouterr().out


def test_export_jsonl_and_csv_per_key(tmp_path):
    path = _log(tmp_path / "a.mcap")
    counts = export(path, tmp_path / "j")
    assert counts == {keys.odom("r1"): 11, keys.scan("r1"): 6}
    lines = (tmp_path / "j" / "liftnav__r1__sensor__odom.jsonl").read_text().splitlines()
    assert json.loads(lines[3])["msg"]["pose"]["x"] == 3.0
    export(path, tmp_path / "c", "csv")
    rows = list(csv.DictReader(open(tmp_path / "c" / "liftnav__r1__sensor__odom.csv")))
    assert len(rows) == 11 and rows[2]["pose.x"] == "2.0" and rows[2]["type"] == "Odometry/1"
    assert (
        json.loads(
            list(csv.DictReader(open(tmp_path / "c" / "liftnav__r1__sensor__scan.csv")))[1][
                "ranges"
            ]
        )
        == [2.0] * 4
    )


class FakeTime:
    """A perf_counter stand-in: sleeping advances it, so timing is exact and instant."""

    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        self.t += 1e-6
        return self.t


def test_replay_timing_remap_and_clock(tmp_path, monkeypatch):
    ft = FakeTime()
    monkeypatch.setattr("shared.logtools.time.sleep", lambda s: setattr(ft, "t", ft.t + s))
    path = _log(tmp_path / "a.mcap", n_odom=6, scan_every=100)
    sent: list[tuple[float, str, bytes]] = []
    stats = replay(
        read_log(path),
        lambda k, d: sent.append((ft.t, k, d)),
        speed=2.0,
        remaps=[("liftnav/r1", "liftnav/r2")],
        clock_hz=20.0,
        now=ft.now,
    )
    data = [(t, k, d) for t, k, d in sent if k != keys.sim_clock()]
    clocks = [(t, decode(d, Clock)) for t, k, d in sent if k == keys.sim_clock()]
    assert [k for _, k, _ in data] == [keys.odom("r2"), keys.scan("r2")] + [
        keys.odom("r2")
    ] * 5  # i == 0 has a scan
    gaps = np.diff([t for t, k, _ in data if k == keys.odom("r2")])
    assert np.allclose(gaps, 0.05, atol=1e-4)  # 100 ms apart in the log, at speed 2
    assert stats.clock_msgs == len(clocks) and len(clocks) >= 5
    # The clock carries the log's time, advancing at 2x wall time.
    (ta, ca), (tb, cb) = clocks[1], clocks[-1]
    assert (cb.header.stamp_ns - ca.header.stamp_ns) / 1e9 == pytest.approx(2 * (tb - ta), rel=1e-3)
    assert ca.real_time_factor == 2.0 and clocks[0][1].header.stamp_ns == pytest.approx(
        1_000_000_000_000, abs=1e6
    )


def test_replay_of_a_log_with_its_own_clock_adds_none(tmp_path):
    msgs = [
        LogMessage(keys.sim_clock(), i, i, "Clock/1", encode(Clock(header=Header(stamp_ns=i))))
        for i in range(3)
    ]
    sent = []
    stats = replay(msgs, lambda k, d: sent.append(k), speed=0, has_own_clock=True)
    assert sent == [keys.sim_clock()] * 3 and stats.clock_msgs == 0


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert liftnav(["log", "info", str(tmp_path / "nope.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such log" in err[0]
    assert liftnav(["log", "replay", str(_log(tmp_path / "a.mcap")), "--remap", "nonsense"]) == 2
