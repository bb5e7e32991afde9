"""elevator_monitor as a real process over a real router: initial floor, door per scan, a ride
confirmed when the door opens, garbage input survived, a clean SIGTERM."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from shared import keys
from shared.building import load_building
from shared.bus import ZenohBus
from shared.codec import decode
from shared.msgs import (
    DoorState,
    FloorState,
    Header,
    LaserScan,
    Pose2D,
    PoseEstimate,
    Pressure,
    TaskStatus,
)
from tests.conftest import REPO

pytestmark = pytest.mark.system
N = 1081
AMIN = -0.75 * math.pi
INC = 1.5 * math.pi / (N - 1)


def _scan(stamp_ns: int, dist_m: float) -> LaserScan:
    a = AMIN + INC * np.arange(N)
    r = np.where(np.cos(a) > 0.05, dist_m / np.maximum(np.cos(a), 1e-3), np.inf).astype(np.float32)
    return LaserScan(
        header=Header(stamp_ns, "laser", "r1"),
        angle_min=AMIN,
        angle_increment=INC,
        range_min=0.05,
        range_max=30.0,
        ranges=r,
    )


def _wait(pred, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def _start_monitor(router: str, building, log) -> subprocess.Popen:
    """The elevator monitor of r1 as a process, starting on floor 2."""
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.elevator_monitor",
            "--config",
            "deploy/params/elevator_monitor.yaml",
            "--robot",
            "r1",
            "--building",
            str(building),
            "--endpoint",
            router,
            "--initial-floor",
            "2",
        ],
        cwd=REPO,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def test_monitor_process_door_floor_ride_and_sigterm(router, gdc_building, tmp_path):
    b = load_building(gdc_building)
    door = b.elevators["east"].stops["2"]
    log = open(tmp_path / "em.log", "w")
    proc = _start_monitor(router, gdc_building, log)
    bus = ZenohBus.connect(router, wait_s=10)
    doors: list[DoorState] = []
    floors: list[FloorState] = []
    bus.subscribe(keys.elevator_door("r1"), lambda k, p: doors.append(decode(p, DoorState, k)))
    bus.subscribe(keys.elevator_floor("r1"), lambda k, p: floors.append(decode(p, FloorState, k)))
    try:
        _wait(
            lambda: bool(bus.alive(keys.alive("elevator_monitor", "r1"))),
            20,
            "the monitor's liveliness",
        )
        t0 = time.time_ns()
        pose = PoseEstimate(
            header=Header(t0, "2/map", "r1"),
            floor_id="2",
            pose=Pose2D(door.center[0], door.center[1] - 1.0, math.pi / 2),
        )
        bus.publish(keys.nav_pose("r1"), pose)
        bus.publish(keys.scan("r1"), b"garbage")  # counted and dropped, not a crash

        state = {"i": 0, "p": 100500.0, "door_m": 1.0}

        def feed(n: int, task: TaskStatus | None = None) -> None:
            for _ in range(n):
                state["i"] += 1
                now = t0 + state["i"] * 100_000_000
                bus.publish(
                    keys.nav_pose("r1"),
                    PoseEstimate(header=Header(now, "2/map", "r1"), floor_id="2", pose=pose.pose),
                )
                bus.publish(keys.scan("r1"), _scan(now, state["door_m"]))
                bus.publish(
                    keys.pressure("r1"),
                    Pressure(header=Header(now, "", "r1"), pressure_pa=state["p"]),
                )
                if task is not None and state["i"] % 5 == 0:
                    bus.publish(
                        keys.task_status("r1"),
                        TaskStatus(
                            header=Header(now, "", "r1"),
                            phase=task.phase,
                            floor_id=task.floor_id,
                            elevator_id="east",
                        ),
                    )
                time.sleep(0.01)

        feed(40, TaskStatus(phase="wait_car", floor_id="2"))
        _wait(lambda: bool(floors) and floors[-1].confirmed, 10, "the initial FloorState")
        # the west door is in range too: reported after it
        east = [d for d in doors if d.elevator_id == "east"]
        assert floors[-1].floor_id == "2" and east[-1].state == "closed"
        ride = TaskStatus(phase="ride", floor_id="2")
        for _ in range(40):  # up one floor (48 Pa) in 4 s
            state["p"] -= 1.2
            feed(1, ride)
        feed(20, ride)  # stopped, door still closed: not confirmed yet
        assert floors[-1].floor_id == "" and floors[-1].level == 3 and not floors[-1].confirmed
        # the door opens: the first second is the door's own pressure pulse, then 0.5 s of evidence
        state["door_m"] = 3.0
        feed(25, ride)
        _wait(lambda: floors[-1].confirmed, 5, "the confirmed stop")
        assert (
            floors[-1].floor_id == "3"
            and [d for d in doors if d.elevator_id == "east"][-1].state == "open"
        )
    finally:
        proc.terminate()
        rc = proc.wait(15)
        bus.close()
        log.close()
    assert rc == 0, (tmp_path / "em.log").read_text()[-2000:]
