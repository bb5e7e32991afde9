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
from shared.security import operator_subject, service_subject, viewer_subject, write_security
from tests.conftest import free_port, wait_port, wait_until

R, B = "r1", "gdc"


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
        viewer_subject(),
    ]
    files = write_security(folder, subjects)
    endpoint, stop_router = _secured_router("tcp", files["router"])
    buses: list[ZenohBus] = []

    def connect(subject: str) -> ZenohBus:
        bus = ZenohBus.connect(endpoint, wait_s=5, auth_file=str(files[subject]))
        buses.append(bus)
        return bus

    yield endpoint, files, folder, connect
    for b in buses:
        b.close()
    stop_router()


def _secured_router(scheme: str, security_file):
    """A router with ``security_file``'s rules in a thread: its endpoint and its stop."""
    port = free_port()
    endpoint = f"{scheme}/127.0.0.1:{port}"
    stop = threading.Event()
    t = threading.Thread(
        target=run_router,
        kwargs={"endpoint": endpoint, "stop": stop, "security_file": str(security_file)},
        daemon=True,
    )
    t.start()
    wait_port(port, 15)

    def stop_router() -> None:
        stop.set()
        t.join(5)

    return endpoint, stop_router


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
    assert wait_until(lambda: at_nav and at_bridge and len(everything) >= 2)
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
    token = nav.declare_alive(keys.alive("nav", R))  # (kept: a dropped token is undeclared)
    assert wait_until(
        lambda: keys.alive("nav", R) in operator.alive(keys.alive_all(), timeout_s=0.5)
    )
    people = connect("people_tracker_r1")  # watches nothing: sees nothing
    assert people.alive(keys.alive_all(), timeout_s=0.5) == []
    token.close()


@pytest.fixture(scope="module")
def tls_router(tmp_path_factory):
    """A router on a mutual-TLS listener with the deployment's CA, and its credentials files."""
    folder = tmp_path_factory.mktemp("tls")
    subjects = [
        service_subject("nav_r1", "nav", R, B),
        service_subject("hw_bridge_r1", "hw_bridge", R, B),
    ]
    files = write_security(folder, subjects, tls_names=("127.0.0.1",))
    endpoint, stop_router = _secured_router("tls", files["router"])
    yield endpoint, files, folder
    stop_router()


def _with_cert(folder, tmp_path, pair, name="nav_r1"):
    """nav's credentials with another certificate in place of its own."""
    from shared.security_tls import write_pair

    cred = json.loads((folder / f"{name}.json").read_text())
    cert, key = write_pair(tmp_path, "other", pair)
    cred["tls"].update(connect_certificate=str(cert), connect_private_key=str(key))
    path = tmp_path / "cred.json"
    path.write_text(json.dumps(cred))
    return str(path)


def test_mutual_tls_carries_the_traffic_and_refuses_foreign_and_expired_certificates(
    tls_router, tmp_path
):
    from shared.security_tls import make_ca, make_leaf

    endpoint, files, folder = tls_router
    nav = ZenohBus.connect(endpoint, wait_s=5, auth_file=str(files["nav_r1"]))
    bridge = ZenohBus.connect(endpoint, wait_s=5, auth_file=str(files["hw_bridge_r1"]))
    try:
        at_nav = _collect(nav, keys.scan(R))
        time.sleep(0.5)
        bridge.publish(keys.scan(R), b"over TLS")
        assert wait_until(lambda: at_nav == [keys.scan(R)])
    finally:
        nav.close()
        bridge.close()
    foreign = _with_cert(folder, tmp_path, make_leaf(make_ca(cn="someone else"), "nav_r1"))
    with pytest.raises(BusError):
        ZenohBus.connect(endpoint, wait_s=1.0, auth_file=foreign)
    from cryptography import x509

    ca_cert = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
    from cryptography.hazmat.primitives.serialization import load_pem_private_key

    ca_key = load_pem_private_key((folder / "ca-key.pem").read_bytes(), None)
    expired = _with_cert(folder, tmp_path, make_leaf((ca_cert, ca_key), "nav_r1", days=-1))
    with pytest.raises(BusError):
        ZenohBus.connect(endpoint, wait_s=1.0, auth_file=expired)
    plain = json.loads(files["nav_r1"].read_text())
    del plain["tls"]  # the password alone, no certificate
    (tmp_path / "plain.json").write_text(json.dumps(plain))
    with pytest.raises(BusError):
        ZenohBus.connect(endpoint, wait_s=1.0, auth_file=str(tmp_path / "plain.json"))


def test_a_wildcard_subscriber_gets_every_message_of_a_declared_publisher(secured):
    """The recorder subscribes to liftnav/**: each publisher must hear of that subscription
    (a publisher that does not drops everything after its first message, unseen)."""
    _, _, _, connect = secured
    nav, recorder = connect("nav_r1"), connect("recorder")
    got = _collect(recorder, "liftnav/health/**")
    time.sleep(0.5)
    for _ in range(20):
        nav.publish(keys.health("nav", R), b"health")
        time.sleep(0.02)
    assert wait_until(lambda: len(got) >= 20)
    assert len(got) == 20


def test_the_viewer_reads_everything_and_drives_nothing(secured):
    _, _, _, connect = secured
    viewer, bridge, nav = connect("viewer"), connect("hw_bridge_r1"), connect("nav_r1")
    seen = _collect(viewer, keys.all_keys())
    at_bridge = _collect(bridge, keys.cmd_vel(R))
    time.sleep(0.5)
    bridge.publish(keys.scan(R), b"scan")
    viewer.publish(keys.cmd_vel(R), b"the viewer may not drive")
    nav.publish(keys.cmd_vel(R), b"nav drives")
    assert wait_until(lambda: keys.scan(R) in seen and at_bridge)
    time.sleep(0.3)
    assert at_bridge == [keys.cmd_vel(R)]  # nav's only (the viewer's own reaches only itself)
