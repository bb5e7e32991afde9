"""nav as a real process with the simulator process over a real router: the map comes from a
small map server in the test (map_mux's role), nav localizes at the sim's start location, takes a
goal over the nav/goal queryable, drives the simulated robot there on sim time, and reports it."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

import pytest

from shared import keys
from shared.building import load_building
from shared.bus import ZenohBus
from shared.codec import decode
from shared.msgs import NavGoal, NavGoalReply, NavStatus, OccupancyGrid, PoseEstimate, RobotTruth
from shared.msgs.base import Pose2D
from tests.conftest import REPO

pytestmark = pytest.mark.system

GOAL = (-2.6, -4.6, 0.0)  # about 3 m east of location 200 along the corridor


def _spawn(args: list[str], log) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        stdout=log,
        stderr=subprocess.STDOUT,
    )


def _map_of(b, floor_id: str) -> OccupancyGrid:
    """The floor's map as map_mux serves it."""
    m = b.load_map(floor_id)
    return OccupancyGrid(
        building=b.name,
        floor_id=floor_id,
        resolution_m=m.resolution_m,
        origin=Pose2D(*m.origin),
        data=m.grid,
        version=1,
    )


def _start_sim_and_nav(router: str, building, sim, logs: dict) -> list[subprocess.Popen]:
    """The simulator and nav on the building's floor 3, on sim time."""
    return [
        _spawn(
            [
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
            logs["sim"],
        ),
        _spawn(
            [
                "services.nav",
                "--config",
                "deploy/params/nav.yaml",
                "--building",
                str(building),
                "--robot",
                "r1",
                "--endpoint",
                router,
                "--use-sim-time",
                "--initial-pose",
                "3:200",
            ],
            logs["nav"],
        ),
    ]


def _finished(status: list, lock, goal_id: str, timeout_s: float):
    """The goal's final status, or None if it does not finish in time."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with lock:
            done = [
                s
                for s in status
                if s.goal_id == goal_id and s.state in ("succeeded", "failed", "canceled")
            ]
        if done:
            return done[-1]
        time.sleep(0.3)
    return None


def test_nav_drives_the_simulated_robot_to_a_goal(router, gdc_building, tmp_path):
    grid = _map_of(load_building(gdc_building), "3")
    sim = tmp_path / "sim.yaml"
    sim.write_text(
        "seed: 5\npeople: {per_floor: 0}\nrobot: {start: '3:200'}\ncamera: {enabled: false}\n"
    )
    logs = {n: open(tmp_path / f"{n}.log", "w") for n in ("sim", "nav")}
    server = ZenohBus.connect(router, wait_s=10)
    server.serve(keys.robot_map("r1"), lambda k, p: grid)  # map_mux's latched map
    status: list[NavStatus] = []
    truth: list[RobotTruth] = []
    poses: list[PoseEstimate] = []
    lock = threading.Lock()

    def keep(lst, typ):
        def cb(key, payload):
            with lock:
                lst.append(decode(payload, typ, key))

        return cb

    server.subscribe(keys.nav_status("r1"), keep(status, NavStatus))
    server.subscribe(keys.truth_robot("r1"), keep(truth, RobotTruth))
    server.subscribe(keys.nav_pose("r1"), keep(poses, PoseEstimate))
    procs = _start_sim_and_nav(router, gdc_building, sim, logs)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            with lock:
                if status and status[-1].state == "idle" and poses:
                    break
            assert all(p.poll() is None for p in procs), "a process exited early"
            time.sleep(0.2)
        with lock:
            assert status and status[-1].state == "idle", (
                f"nav not ready: {status[-1] if status else 'no status'}"
            )
            assert (
                poses[-1].floor_id == "3"
                and math.hypot(poses[-1].pose.x + 5.45, poses[-1].pose.y + 4.75) < 0.5
            )
        replies = server.query(
            keys.nav_goal("r1"),
            NavGoal(
                goal_id="sys1", floor_id="3", x=GOAL[0], y=GOAL[1], yaw=GOAL[2], tolerance_m=0.3
            ),
            timeout_s=10,
        )
        reply = decode(replies[0][1], NavGoalReply)
        assert reply.accepted, reply.reason
        rejected = decode(
            server.query(
                keys.nav_goal("r1"),
                NavGoal(goal_id="sys2", floor_id="2", x=0.0, y=0.0),
                timeout_s=10,
            )[0][1],
            NavGoalReply,
        )
        assert not rejected.accepted and "floor" in rejected.reason
        final = _finished(status, lock, "sys1", timeout_s=120)
        assert final is not None, "goal not finished within 120 s"
        assert final.state == "succeeded", final.reason
        with lock:
            t = truth[-1]
        assert math.hypot(t.pose.x - GOAL[0], t.pose.y - GOAL[1]) < 0.45
        assert t.collision_count == 0
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
        server.close()
        for f in logs.values():
            f.close()
    assert procs[1].returncode == 0, (tmp_path / "nav.log").read_text()[-3000:]
