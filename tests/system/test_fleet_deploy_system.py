"""`liftnav up` of a fleet file (deploy/fleet.yaml cut down to routers, links and recorders, two
robots): each host a supervisord group on its own loopback address, the robots' recorders seen
alive from the building's router through the router mesh, `liftnav status` host by host,
`liftnav down`."""

from __future__ import annotations

import time

import pytest
import yaml

from shared import keys
from shared.bus import BusError, ZenohBus
from shared.cli import main as liftnav
from shared.deploy import down, load_deployment, program_states
from shared.security import operator_auth
from tests.conftest import REPO, free_port

pytestmark = [pytest.mark.system, pytest.mark.slow]  # about 45 s: 8 programs on 3 hosts


def test_a_fleet_comes_up_host_by_host_and_its_services_meet_through_the_router_mesh(
    tmp_path, capsys
) -> None:
    raw = yaml.safe_load((REPO / "deploy" / "fleet.yaml").read_text())
    raw.update(name="fleettest", root=str(REPO), robots={"count": 2}, port=free_port())
    raw["vars"]["starts"] = "2:200,2:302"
    keep = {"router", "link", "recorder"}
    for host in raw["hosts"].values():
        host["programs"] = [p for p in host["programs"] if p.get("name", p.get("service")) in keep]
    path = tmp_path / "fleettest.yaml"
    path.write_text(yaml.safe_dump(raw))
    run_dir = tmp_path / "run"
    d = load_deployment(path, run_dir=run_dir)
    try:
        assert liftnav(["up", str(path), "--run-dir", str(run_dir), "--wait-s", "60"]) == 0
        states = program_states(d)
        assert set(states) == {
            "building:router",
            "building:recorder",
            "r1:link",
            "r1:router",
            "r1:recorder",
            "r2:link",
            "r2:router",
            "r2:recorder",
        }
        assert d.security and d.endpoint.startswith("tls/")  # on by default in a fleet
        with pytest.raises(BusError):  # no credentials, no certificate: refused
            ZenohBus.connect(d.endpoint, wait_s=1.0)
        bus = ZenohBus.connect(d.endpoint, wait_s=10, auth_file=operator_auth(d))  # building's
        try:
            end, alive = time.monotonic() + 60, set()
            while time.monotonic() < end and not {("recorder", "r1"), ("recorder", "r2")} <= alive:
                alive = {
                    tuple(k.split("/")[2:4]) for k in bus.alive(keys.alive_all(), timeout_s=2.0)
                }
                time.sleep(0.5)
            assert {
                ("recorder", "r1"),
                ("recorder", "r2"),
            } <= alive  # through r1's and r2's routers
        finally:
            bus.close()
        capsys.readouterr()
        assert liftnav(["status", str(path), "--run-dir", str(run_dir), "--wait-s", "2"]) == 0
        out = capsys.readouterr().out
        assert "host building (tls/127.0.0.2:" in out and "host r2 (tls/127.0.0.4:" in out
        assert "r2:recorder" in out and "RUNNING" in out
        assert liftnav(["down", str(path), "--run-dir", str(run_dir)]) == 0
        assert program_states(d) is None
    finally:
        down(d)
