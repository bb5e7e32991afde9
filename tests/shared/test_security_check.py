"""`liftnav security check`: what a deployment leaves open."""

from __future__ import annotations

import json

import yaml

from shared.cli import main as liftnav
from shared.deploy import load_deployment, resolve
from shared.security_check import findings, report
from tests.conftest import REPO


def test_an_open_single_robot_deployment_is_flagged_service_by_service(tmp_path):
    d = load_deployment(resolve("sim", REPO), run_dir=tmp_path / "run")
    open_ = findings(d)
    assert (
        "host local: router on tcp/127.0.0.1:7447 lets any client in (no authentication)" in open_
    )
    assert "host local: service nav_r1 has no credentials" in open_
    assert not findings(load_deployment(resolve("sim", REPO), run_dir=tmp_path / "r", secure=True))


def test_a_listener_beyond_loopback_or_a_plain_link_between_hosts_is_flagged(tmp_path):
    raw = yaml.safe_load((REPO / "deploy" / "fleet.yaml").read_text())
    raw.update(root=str(REPO), security=False)
    raw["hosts"]["building"]["address"] = "10.1.2.3"  # a real network
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(raw))
    open_ = findings(load_deployment(path, run_dir=tmp_path / "run"))
    assert "host building: listener tcp/10.1.2.3:7450 beyond loopback without TLS" in open_
    assert "host r1: link to tcp/127.0.0.3:7451 is plain TCP between hosts" in open_
    secured = load_deployment(path, run_dir=tmp_path / "run", secure=True)
    assert findings(secured) == []
    rep = report(secured)
    assert rep["subjects"]["r1_nav"]["publishes"][0] == "liftnav/r1/cmd/vel"


def test_the_command_exits_1_when_anything_is_open(capsys):
    assert liftnav(["security", "check", "sim", "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert rep["security"] is False and rep["open"]
    assert liftnav(["security", "check", "fleet"]) == 0
    assert "open: 0" in capsys.readouterr().out
