"""``liftnav log rerun`` as a user runs it: the command, the service as its own process on the
rerun's own router, the short recorded elevator_monitor log replayed at its recorded timing,
with a deliberately changed parameter."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from shared import keys
from tests.conftest import REPO
from tests.shared.rerun_log import OCCLUDED_FROM_S, SIM_T0_NS, STEP_NS, record_monitor_log

pytestmark = pytest.mark.system


def test_rerun_process_parts_where_the_changed_parameter_acts(tmp_path):
    log = record_monitor_log(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "log",
            "rerun",
            "elevator_monitor",
            str(log),
            "--diff",
            "--json",
            "--set",
            "door.max_occluded_fraction=0.5",
            "--out",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 1, proc.stderr[-2000:]  # 1: the outputs part
    report = json.loads(proc.stdout)
    assert report["mode"] == "process" and report["inputs"] > 150
    door = report["first_difference"][keys.elevator_door("r1")]
    assert (door["stamp_ns"], door["field"], door["recorded"], door["rerun"]) == (
        SIM_T0_NS + int(OCCLUDED_FROM_S * 1e9) + STEP_NS,
        "state",
        "unknown",
        "closed",
    )
    # the changed door parameter leaves the floor estimate alone; in process mode a loaded
    # machine can deliver one of its ~60 outputs past the comparison's stamp window
    floor = report["keys"][keys.elevator_floor("r1")]
    assert floor["agreement"] >= 0.95, floor
    assert (out / "timeline.png").exists() and (out / "elevator_monitor.log").exists()
    assert "elevator_monitor up" in (out / "elevator_monitor.log").read_text()
