"""A short mission on a small generated building, every service a real process under
supervisord over a real router: floor 1 lobby -> floor 2 lobby by elevator."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO

# About 90 s on the 2-core machine; CI runs it (issue 8 asks for a short mission in CI).
pytestmark = [pytest.mark.system]


def _down(out) -> None:
    from shared.deploy import down, load_deployment

    if (out / "deployment.yaml").exists():
        down(load_deployment(out / "deployment.yaml", run_dir=out / "run"))


# slow: a whole mission, and on 2 cores it fails in about half the runs (nav reports no progress
# in the car's doorway and the planner backs out; issue 15): make test-all, liftnav bench mission
@pytest.mark.slow
@pytest.mark.timeout(600)
def test_short_mission_rides_the_elevator(tmp_path) -> None:
    out = tmp_path / "demo"
    try:
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "shared.cli",
                "demo",
                "--floors",
                "2",
                "--start",
                "1:lobby",
                "--to",
                "2:lobby",
                "--people",
                "1",
                "--no-camera",
                "--seed",
                "3",
                "--timeout-s",
                "300",
                "--json",
                "--out",
                str(out),
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=540,
        )
    finally:
        _down(out)  # a killed demo must not leave supervisord and the services running
    assert proc.stdout.strip(), proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["success"], (report.get("last_error"), proc.stderr[-3000:])
    assert (
        report["outcome"] == "succeeded" and report["rides"] >= 1
    )  # a door closing before the exit means one more ride
    assert report["collisions"] == 0
    assert report["final_error_m"] is not None and report["final_error_m"] < 0.5
    assert all(
        report["phase_durations_s"][p] > 0
        for p in ("go_to_elevator", "wait_car", "enter", "ride", "go_to_destination")
    )
    assert {p.rsplit("/", 1)[-1] for p in report["pngs"]} == {"floor_1.png", "floor_2.png"}
    assert report["log"], "the recorder wrote no MCAP file"
    info = subprocess.run(
        [sys.executable, "-m", "shared.cli", "log", "info", report["log"][0]],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert info.returncode == 0 and "task/status" in info.stdout
    assert proc.returncode == 0
