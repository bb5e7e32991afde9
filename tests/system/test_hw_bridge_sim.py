"""The simulator node over a real zenoh router: every sensor stream arrives at its rate with
sim-time stamps that follow the sim clock; cmd/vel moves the robot (truth) and the watchdog
stops it."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections import defaultdict

import pytest

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode
from shared.msgs import Clock, LaserScan, Odometry, Pressure, RGBDFrame, RobotTruth, Twist
from tests.conftest import REPO

pytestmark = pytest.mark.system


def _start_sim(router: str, building, sim) -> subprocess.Popen:
    """The simulator of r1 as a process, its output piped."""
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.hw_bridge",
            "--config",
            "deploy/params/hw_bridge.yaml",
            "--building",
            str(building),
            "--sim",
            str(sim),
            "--robot",
            "r1",
            "--endpoint",
            router,
        ],
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


def _wait_sim_s(got, lock, sim_s: float, each_tick, wall_cap_s: float = 60.0) -> None:
    """Call ``each_tick`` every 50 ms until the sim clock has advanced ``sim_s``."""

    def now_ns() -> int | None:
        with lock:
            clock = got[keys.sim_clock()]
            return clock[-1][1] if clock else None

    end = time.monotonic() + wall_cap_s
    start = now_ns()
    while time.monotonic() < end:
        each_tick()
        t = now_ns()
        if start is None:
            start = t
        elif t is not None and (t - start) / 1e9 >= sim_s:
            return
        time.sleep(0.05)
    raise AssertionError(f"the sim clock did not advance {sim_s} s in {wall_cap_s} s")


def test_sensor_rates_and_stamps_over_zenoh(router, gdc_building, tmp_path):
    sim = tmp_path / "sim.yaml"
    sim.write_text("seed: 3\npeople: {per_floor: 2}\nrobot: {start: '2:elevator_east_front'}\n")
    proc = _start_sim(router, gdc_building, sim)
    bus = ZenohBus.connect(router)
    got: dict[str, list[tuple[float, int]]] = defaultdict(list)
    lock = threading.Lock()
    types = {
        keys.scan("r1"): LaserScan,
        keys.odom("r1"): Odometry,
        keys.pressure("r1"): Pressure,
        keys.rgbd("r1"): RGBDFrame,
        keys.sim_clock(): Clock,
        keys.truth_robot("r1"): RobotTruth,
    }

    def on(key: str, payload: bytes) -> None:
        msg = decode(payload, types[key], key)
        with lock:
            got[key].append((time.monotonic(), msg.header.stamp_ns, msg))

    subs = [bus.subscribe(k, on) for k in types]
    try:
        end = time.monotonic() + 40
        while time.monotonic() < end and len(got[keys.rgbd("r1")]) < 3:
            time.sleep(0.1)
        assert got[keys.scan("r1")], "no scan within 40 s"
        with lock:
            for k in got:
                got[k].clear()
        # drive forward for 2 s of sim time, then stop commanding and let 2 s of sim time pass
        # (the watchdog); sim time, so a loaded machine only makes the test slower
        _wait_sim_s(got, lock, 2.0, lambda: bus.publish(keys.cmd_vel("r1"), Twist(linear_mps=0.3)))
        _wait_sim_s(got, lock, 2.0, lambda: None)
        with lock:
            snap = {k: list(v) for k, v in got.items()}
    finally:
        for s in subs:
            s.close()
        bus.close()
        proc.terminate()
        out = proc.communicate(timeout=15)[0].decode(errors="replace")
    assert proc.returncode == 0, out[-2000:]
    clock = snap[keys.sim_clock()]
    rtf = [m.real_time_factor for _, _, m in clock]
    for key, lo_hz, hi_hz in [
        (keys.scan("r1"), 20, 20),
        (keys.odom("r1"), 50, 50),
        (keys.pressure("r1"), 20, 20),
        (keys.rgbd("r1"), 10, 10),
    ]:
        samples = snap[key]
        assert len(samples) > 5, f"{key}: only {len(samples)} samples"
        stamps = [s for _, s, _ in samples]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False)), (
            f"{key}: stamps not increasing"
        )
        span_s = (stamps[-1] - stamps[0]) / 1e9
        # rate in sim time: exact by construction of the schedule
        rate_sim = (len(stamps) - 1) / span_s
        assert lo_hz * 0.9 <= rate_sim <= hi_hz * 1.1, f"{key}: {rate_sim:.1f} Hz in sim time"
        # stamps are sim time: they lie within the clock's range
        assert clock[0][1] - 1e9 <= stamps[0] and stamps[-1] <= clock[-1][1] + 1e9
    # the published RTF is the one achieved: sim clock over wall clock, never above the target
    wall_s = clock[-1][0] - clock[0][0]
    achieved = (clock[-1][1] - clock[0][1]) / 1e9 / wall_s
    assert 0.0 < min(rtf) and max(rtf) <= 1.05, f"sim published RTF {min(rtf)}..{max(rtf)}"
    assert achieved <= 1.1, f"sim clock ran {achieved:.2f}x wall time"
    truth = [m for _, _, m in snap[keys.truth_robot("r1")]]
    moved = abs(truth[-1].pose.x - truth[0].pose.x) + abs(truth[-1].pose.y - truth[0].pose.y)
    assert moved > 0.1, "cmd/vel did not move the robot"
    assert truth[-1].linear_mps == 0.0, "watchdog did not stop the base"
    scan = snap[keys.scan("r1")][-1][2]
    assert len(scan.ranges) == 1081 and scan.ranges.dtype.name == "float32"
    frame = snap[keys.rgbd("r1")][-1][2]
    assert frame.depth_mm.shape == (240, 320) and frame.rgb_jpeg[:2] == b"\xff\xd8" and frame.fx > 0
