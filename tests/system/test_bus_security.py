"""A router with the access rules and credentials of ``shared.security``, real zenoh on
loopback: each service may do only what its spec declares, unknown clients are refused."""

from __future__ import annotations

import json
import os
import stat
import threading
import time

import pytest

from shared import keys
from shared.bus import BusError, ZenohBus, run_router
from shared.security import operator_subject, service_subject, write_security
from tests.conftest import free_port, wait_port

R, B = "r1", "gdc"


def _wait(pred, timeout_s=3.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    """A secured router in a thread and the credentials files of five subjects."""
    folder = tmp_path_factory.mktemp("security")
    subjects = [
        service_subject("nav_r1", "nav", R, B, sim_time=True),
        service_subject("hw_bridge_r1", "hw_bridge", R, B),
        service_subject("people_tracker_r1", "people_tracker", R, B, sim_time=True),
        service_subject("task_planner_r1", "task_planner", R, B, sim_time=True),
        service_subject("recorder", "recorder", R, B),
        operator_subject(),
    ]
    files = write_security(folder, subjects)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    stop = threading.Event()
    t = threading.Thread(
        target=run_router,
        kwargs={"endpoint": endpoint, "stop": stop, "security_file": str(files["router"])},
        daemon=True,
    )
    t.start()
    wait_port(port, 15)
    buses: list[ZenohBus] = []

    def connect(subject: str) -> ZenohBus:
        bus = ZenohBus.connect(endpoint, wait_s=5, auth_file=str(files[subject]))
        buses.append(bus)
        return bus

    yield endpoint, files, folder, connect
    for b in buses:
        b.close()
    stop.set()
    t.join(5)


def _collect(bus: ZenohBus, key: str) -> list[str]:
    got: list[str] = []
    bus.subscribe(key, lambda k, p: got.append(k))
    return got


def test_credentials_are_private_files(secured):
    _, files, folder, _ = secured
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    for name in ("users.txt", "nav_r1.json", "router.json"):
        assert stat.S_IMODE((folder / name).stat().st_mode) == 0o600
    cred = json.loads(files["nav_r1"].read_text())
    assert cred["user"] == "nav_r1" and len(cred["password"]) >= 24


def test_a_client_without_or_with_wrong_credentials_is_refused(secured, tmp_path):
    endpoint = secured[0]
    os.environ.pop("LIFTNAV_ZENOH_AUTH", None)
    with pytest.raises(BusError):
        ZenohBus.connect(endpoint, wait_s=1.0)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"user": "nav_r1", "password": "guessed"}))
    with pytest.raises(BusError):
        ZenohBus.connect(endpoint, wait_s=1.0, auth_file=str(wrong))


def test_declared_traffic_flows_and_the_rest_is_denied(secured):
    _, _, _, connect = secured
    nav, bridge = connect("nav_r1"), connect("hw_bridge_r1")
    people, operator = connect("people_tracker_r1"), connect("operator")
    recorder = connect("recorder")
    at_nav = _collect(nav, keys.scan(R))
    at_bridge = _collect(bridge, keys.cmd_vel(R))
    everything = _collect(recorder, keys.all_keys())
    time.sleep(0.5)
    bridge.publish(keys.scan(R), b"scan from the bridge")
    nav.publish(keys.cmd_vel(R), b"nav drives")
    people.publish(keys.cmd_vel(R), b"people_tracker may not drive")
    operator.publish(keys.scan(R), b"the operator may not fake a scan")
    assert _wait(lambda: at_nav and at_bridge and len(everything) >= 2)
    time.sleep(0.5)
    assert at_nav == [keys.scan(R)]  # not the operator's
    assert at_bridge == [keys.cmd_vel(R)]  # nav's only, not people_tracker's
    assert sorted(everything) == sorted([keys.scan(R), keys.cmd_vel(R)])


def test_only_the_declared_caller_can_send_a_mission(secured):
    _, _, _, connect = secured
    planner, operator, people = (
        connect("task_planner_r1"),
        connect("operator"),
        connect("people_tracker_r1"),
    )
    asked: list[bytes | None] = []

    def on_goal(key, payload):
        asked.append(payload)
        return b"accepted"

    planner.serve(keys.task_goal(R), on_goal)
    time.sleep(0.5)
    assert [p for _, p in operator.query(keys.task_goal(R), b"go", timeout_s=2.0)] == [b"accepted"]
    assert people.query(keys.task_goal(R), b"go too", timeout_s=1.0) == []
    assert asked == [b"go"]


def test_the_operator_sees_the_services_alive(secured):
    _, _, _, connect = secured
    nav, operator = connect("nav_r1"), connect("operator")
    nav.declare_alive(keys.alive("nav", R))
    assert _wait(lambda: keys.alive("nav", R) in operator.alive(keys.alive_all(), timeout_s=0.5))
