"""deploy/fleet.yaml: hosts on their own loopback addresses, each robot's router linked to the
building's, each host a supervisord group; bad files get one line naming the field."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from shared.deploy import DeployError, load_deployment, supervisord_conf

REPO = Path(__file__).resolve().parents[2]
FLEET = REPO / "deploy" / "fleet.yaml"


def test_the_fleet_file_lays_out_a_building_host_and_one_host_per_robot(tmp_path) -> None:
    d = load_deployment(FLEET, run_dir=tmp_path / "run")
    assert d.security
    assert d.robots == ("r1", "r2", "r3") and d.endpoint == "tls/127.0.0.2:7450"
    hosts = {p.host for p in d.programs}
    assert hosts == {"building", "r1", "r2", "r3"}
    by = {(p.host, p.process): p for p in d.programs}
    assert {proc for h, proc in by if h == "building"} == {
        "router",
        "recorder",
        "hw_bridge",
        "map_mux",
    }
    assert {proc for h, proc in by if h == "r2"} == {
        "link",
        "router",
        "recorder",
        "elevator_monitor",
        "people_tracker",
        "nav",
        "task_planner",
    }
    # each robot host on its own address; its services on its own router; its router linked (through
    # its link relay) to the building's
    assert "--endpoint tls/127.0.0.4:7450" in by[("r2", "nav")].command
    assert (
        "--robot r2" in by[("r2", "nav")].command
        and "--initial-pose 2:200" in by[("r2", "nav")].command
    )
    assert "--initial-floor 2" in by[("r2", "elevator_monitor")].command
    assert "--connect tls/127.0.0.4:7451" in by[("r2", "router")].command
    assert "--listen tls/127.0.0.4:7451 --to tls/127.0.0.2:7450" in by[("r2", "link")].command
    sim = by[("building", "hw_bridge")].command
    assert (
        "--robots r1,r2,r3" in sim
        and "--robot-endpoints tls/127.0.0.3:7450,tls/127.0.0.4:7450,tls/127.0.0.5:7450" in sim
    )
    assert "--endpoint tls/127.0.0.2:7450" in sim and "--use-sim-time" in sim
    assert "--robot building" in by[("building", "recorder")].command  # not r1's: its own Health
    assert (
        "liftnav/r3/**" in by[("r3", "recorder")].command
        and "liftnav/building/**" in by[("building", "recorder")].command
    )
    sec = tmp_path / "run" / "security"  # secured by default: every client, every router
    assert by[("r2", "nav")].environment["LIFTNAV_ZENOH_AUTH"] == str(sec / "r2_nav.json")
    assert by[("r2", "router")].environment["LIFTNAV_ZENOH_ROUTER"] == str(sec / "router_r2.json")
    conf = supervisord_conf(d)
    assert "[group:r2]" in conf and "programs=r2_link,r2_router,r2_recorder" in conf
    assert "process_name=nav" in conf


def test_an_open_fleet_is_plain_tcp_without_credentials(tmp_path) -> None:
    d = load_deployment(FLEET, run_dir=tmp_path / "run", secure=False)
    assert not d.security and d.endpoint == "tcp/127.0.0.2:7450"
    assert all("LIFTNAV_ZENOH_AUTH" not in p.environment for p in d.programs)


def test_the_fleet_routers_are_reached_at_their_own_and_their_links_addresses(tmp_path) -> None:
    from shared.security import deployment_routers, deployment_subjects

    d = load_deployment(FLEET, run_dir=tmp_path / "run")
    routers = deployment_routers(d)
    assert routers["router_r2"] == ("127.0.0.4",)
    assert routers["router_building"] == ("127.0.0.2", "127.0.0.3", "127.0.0.4", "127.0.0.5")
    subjects = {s.name: s for s in deployment_subjects(d)}
    sim = subjects["building_hw_bridge"]
    assert "liftnav/*/sensor/scan" in sim.publishes  # every robot's devices
    assert "liftnav/alive/hw_bridge/*" in sim.tokens  # and their liveliness, robot by robot
    assert "liftnav/r2/cmd/vel" in subjects["r2_nav"].publishes


def test_the_fleet_size_and_port_come_from_the_file_or_the_caller(tmp_path) -> None:
    raw = yaml.safe_load(FLEET.read_text())
    raw["root"], raw["robots"] = str(REPO), {"count": 5}
    raw["vars"]["starts"] = ",".join(["2:200"] * 5)
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(raw))
    d = load_deployment(path, endpoint="tcp/127.0.0.2:9100", run_dir=tmp_path / "run")
    assert d.robots == ("r1", "r2", "r3", "r4", "r5") and d.endpoint == "tls/127.0.0.2:9100"
    assert any("--endpoint tls/127.0.0.7:9100" in p.command for p in d.programs if p.host == "r5")


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda r: r.update(robots={"count": 0}), "robots.count: must be a whole number"),
        (lambda r: r["hosts"].pop("robot"), "hosts: must have exactly `building` and `robot`"),
        (
            lambda r: r["hosts"]["robot"].update(address="10.0.0.300"),
            "hosts.robot.address: not an IPv4 address",
        ),
        (
            lambda r: r["hosts"]["robot"].update(address="127.0.0.2"),
            "overlap the building's address",
        ),
        (lambda r: r["vars"].update(starts="2:200"), "vars.starts: 1 starts for 3 robots"),
        (
            lambda r: r["hosts"]["robot"]["programs"].append({"service": "nav", "colour": "red"}),
            "unknown field",
        ),
    ],
)
def test_a_bad_fleet_file_is_named_with_its_field(tmp_path, change, message) -> None:
    raw = yaml.safe_load(FLEET.read_text())
    raw["root"] = str(REPO)
    change(raw)
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(DeployError, match=message):
        load_deployment(path, run_dir=tmp_path / "run")
