"""Restarts with real processes under supervisord: the router killed (every service reports the
outage in its Health and goes on), the task planner killed in the middle of a ride (the mission
resumes and succeeds)."""

from __future__ import annotations

import argparse
import os
import signal
import time

import pytest
import yaml

from shared import keys
from shared.bus import ZenohBus
from shared.codec import DecodeError, decode
from shared.deploy import down, load_deployment, program_states, up
from shared.msgs import Health
from tests.conftest import REPO, free_port

pytestmark = pytest.mark.system


def _deployment(tmp_path, services: tuple[str, ...]):
    spec = yaml.safe_load((REPO / "deploy" / "sim.yaml").read_text())
    spec.update(name="restarts", root=str(REPO), endpoint=f"tcp/127.0.0.1:{free_port()}")
    spec["programs"] = [
        p for p in spec["programs"] if p.get("name") == "router" or p.get("service") in services
    ]
    path = tmp_path / "restarts.yaml"
    path.write_text(yaml.safe_dump(spec))
    return load_deployment(path, run_dir=tmp_path / "run")


def _kill(d, program: str) -> int:
    pid = program_states(d)[program][1]
    os.kill(pid, signal.SIGKILL)
    return pid


@pytest.mark.timeout(240)
def test_after_a_router_restart_every_service_reports_the_outage_and_goes_on(tmp_path):
    d = _deployment(tmp_path, ("recorder", "map_mux"))
    health: dict[str, Health] = {}

    def on_health(key: str, payload: bytes) -> None:
        try:
            h = decode(payload, Health, key)
        except DecodeError:
            return
        health[h.service] = h

    try:
        states = up(d, wait_s=60)
        assert all(s == "RUNNING" for s, _ in states.values()), states
        bus = ZenohBus.connect(d.endpoint, wait_s=30, name="test")
        bus.subscribe(keys.health_all(), on_health)
        end = time.monotonic() + 60
        while time.monotonic() < end and not all(
            health.get(s) and health[s].link == "up" for s in ("recorder", "map_mux")
        ):
            time.sleep(0.3)
        assert {health[s].link for s in ("recorder", "map_mux")} == {"up"}, health
        _kill(d, "router")
        health.clear()
        end = (
            time.monotonic() + 90
        )  # supervisord restarts the router; clients and this bus reconnect
        while time.monotonic() < end and not all(
            health.get(s) and health[s].link_outages >= 1 and health[s].link == "up"
            for s in ("recorder", "map_mux")
        ):
            time.sleep(0.5)
        for s in ("recorder", "map_mux"):
            h = health.get(s)
            assert h is not None and h.link == "up" and h.link_outages == 1, (s, h)
        maps = bus.query(keys.building_maps("gdc"), timeout_s=5.0)
        assert len(maps) == 2  # map_mux serves again after the outage
        bus.close()
    finally:
        down(d)


@pytest.mark.slow  # a whole mission (3-6 min on 2 cores): make test-all, liftnav bench faults
@pytest.mark.timeout(700)
def test_a_mission_survives_its_planner_killed_mid_ride(tmp_path):
    from missions.demo import run_demo
    from missions.faults import Killer

    killer = Killer("task_planner", "ride", 3.0)
    args = argparse.Namespace(
        building=None,
        start="1:lobby",
        to="2:lobby",
        seed=3,
        floors=2,
        people=1,
        out=str(tmp_path / "demo"),
        timeout_s=360.0,
        no_camera=True,
        stress=0,
    )
    report = run_demo(args, during=killer)
    assert killer.killed_at_s is not None, "the mission never rode: nothing was killed"
    assert report["success"], (report.get("last_error"), report.get("transitions"))
    assert report["planner_restarts"] == 1 and report["collisions"] == 0
    assert any(
        "resuming mission" in line
        for line in (tmp_path / "demo" / "run" / "logs" / "task_planner_r1.log")
        .read_text()
        .splitlines()
    )
