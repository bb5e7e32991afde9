"""people_tracker as a real process over a real router: scans and poses in, PeopleTracks out,
Health and liveliness, a clean SIGTERM, and one-line errors for a bad config or missing model."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode
from shared.msgs import Health, PeopleTracks
from tests.people_tracker.helpers import pose_msg, rgbd_msg, scan_msg

pytestmark = pytest.mark.system
REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "deploy" / "params" / "people_tracker.yaml"


def _start(router: str, *extra: str, log: Path) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "services.people_tracker",
        "--config",
        str(PARAMS),
        "--robot",
        "r1",
        "--endpoint",
        router,
        *extra,
    ]
    return subprocess.Popen(
        cmd,
        cwd=REPO,
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def test_tracks_over_zenoh_and_stops_on_sigterm(router, gdc_building, tmp_path):
    proc = _start(router, "--building", str(gdc_building), log=tmp_path / "pt.log")
    bus = ZenohBus.connect(router, wait_s=10)
    got: list[PeopleTracks] = []
    health: list[Health] = []
    bus.subscribe(keys.people("r1"), lambda k, p: got.append(decode(p, PeopleTracks, k)))
    bus.subscribe(
        keys.health("people_tracker", "r1"), lambda k, p: health.append(decode(p, Health, k))
    )
    try:
        end = time.monotonic() + 30
        while not bus.alive(keys.alive("people_tracker", "r1")):
            assert proc.poll() is None, (tmp_path / "pt.log").read_text()
            assert time.monotonic() < end, "no liveliness token"
            time.sleep(0.2)
        pose = (4.05, -5.15, 3.017)  # GDC floor 2, location "200": free space 2 m ahead

        def ahead(fwd: float, left: float) -> tuple[float, float]:
            c, s = math.cos(pose[2]), math.sin(pose[2])
            return (pose[0] + c * fwd - s * left, pose[1] + s * fwd + c * left)

        t0 = time.time_ns()
        grey = np.full((240, 320, 3), 128, np.uint8)
        k, seen = 0, None
        end = time.monotonic() + 30  # a person walking along +y at 0.5 m/s until tracked
        while seen is None and time.monotonic() < end:
            t = t0 + k * 100_000_000
            person = ahead(2.0, -0.5 + 0.05 * (k % 60))
            bus.publish(keys.nav_pose("r1"), pose_msg("r1", t, "2", pose))
            bus.publish(keys.scan("r1"), scan_msg("r1", t, pose, [person]))
            depth = np.zeros((240, 320), np.uint16)
            intrinsics = (277.0, 277.0, 159.5, 119.5)
            bus.publish(keys.rgbd("r1"), rgbd_msg("r1", t, grey, depth, intrinsics), drop_ok=True)
            time.sleep(0.1)
            k += 1
            if k >= 30 and got:
                last = got[-1]
                assert last.floor_id == "2" and last.header.frame == "2/map"
                seen = next((tr for tr in last.tracks if tr.sensors == ["legs"]), None)
        assert seen is not None, f"no legs track after {k} scans ({len(got)} outputs)"
        assert math.dist((seen.x, seen.y), person) < 0.5, (seen, person)
        scan_key = keys.scan("r1")
        end = time.monotonic() + 10
        while not (health and health[-1].msgs_in.get(scan_key, 0) >= k) and time.monotonic() < end:
            time.sleep(0.2)
        time.sleep(1.5)  # the last scans through the tracker, and a Health after them
        # a tracker behind the lidar skips to the newest scan: each scan tracked or counted dropped
        h = health[-1]
        tracked = len(got) + h.dropped.get(scan_key, 0)
        assert tracked >= h.msgs_in.get(scan_key, 0) - 1, (len(got), h)
        assert health and health[-1].service == "people_tracker"
        assert (
            "ms/frame" in health[-1].detail and health[-1].msgs_in.get(keys.rgbd("r1"), 0) >= 10
        ), health[-1]
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        bus.close()


def test_bad_config_and_missing_model_exit_with_one_line(router, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("gate_chi2: -1\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.people_tracker",
            "--config",
            str(bad),
            "--robot",
            "r1",
            "--endpoint",
            router,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "gate_chi2" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    cfg = tmp_path / "nomodel.yaml"
    cfg.write_text(f"model_dir: {tmp_path / 'nothing'}\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.people_tracker",
            "--config",
            str(cfg),
            "--robot",
            "r1",
            "--endpoint",
            router,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "make setup" in r.stderr, r.stderr
