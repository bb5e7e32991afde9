"""Credentials and access rules made from the services' declared ports (no router here; the
rules over real zenoh are in tests/system/test_bus_security.py)."""

from __future__ import annotations

import json

import pytest

from shared import keys
from shared.deploy import load_deployment, resolve, supervisord_conf
from shared.security import (
    AUTH_ENV,
    ROUTER_ENV,
    SecurityError,
    access_control,
    client_security,
    deployment_subjects,
    operator_subject,
    router_security,
    service_subject,
    write_security,
)
from tests.conftest import REPO


def test_a_service_subject_has_exactly_its_declared_ports_and_its_own_keys():
    nav = service_subject("nav_r1", "nav", "r1", "gdc", sim_time=True)
    assert keys.cmd_vel("r1") in nav.publishes and keys.health("nav", "r1") in nav.publishes
    assert keys.served_request(keys.nav_goal("r1")) in nav.publishes  # the log's echo
    assert keys.scan("r1") in nav.subscribes and keys.sim_clock() in nav.subscribes
    assert nav.serves == (keys.nav_goal("r1"),)
    assert nav.tokens == (keys.alive("nav", "r1"),)
    assert keys.scan("r1") not in nav.publishes and keys.task_goal("r1") not in nav.serves
    mux = service_subject("map_mux", "map_mux", "r1", "gdc")
    assert mux.tokens == (keys.alive("map_mux", "gdc"),)  # a building-wide service: no robot
    assert keys.sim_clock() not in mux.subscribes  # on wall time


def test_rules_deny_by_default_and_give_each_subject_its_own_policy():
    acl = access_control([service_subject("nav_r1", "nav", "r1", "gdc"), operator_subject()])
    assert acl["enabled"] and acl["default_permission"] == "deny"
    by_id = {r["id"]: r for r in acl["rules"]}
    assert by_id["nav_r1:publishes:ingress"]["messages"] == ["put", "delete"]
    assert keys.cmd_vel("r1") in by_id["nav_r1:publishes:ingress"]["key_exprs"]
    assert by_id["nav_r1:subscribes:egress"]["messages"] == ["put", "delete"]
    assert by_id["operator:queries:ingress"]["key_exprs"] == [
        "liftnav/*/task/cancel",
        "liftnav/*/task/goal",
    ]
    policies = {p["id"]: p for p in acl["policies"]}
    assert all(r.startswith("nav_r1:") for r in policies["nav_r1"]["rules"])
    assert {s["id"]: s["usernames"] for s in acl["subjects"]}["operator"] == ["operator"]


def test_written_credentials_are_read_back_and_bad_files_are_named(tmp_path):
    files = write_security(tmp_path / "sec", [operator_subject()])
    auth = client_security(str(files["operator"]))["usrpwd"]
    assert auth["user"] == "operator"
    users = (tmp_path / "sec" / "users.txt").read_text().split()
    assert users == [f"operator:{auth['password']}"]
    router = router_security(str(files["router"]))
    assert router["usrpwd"]["dictionary_file"] == str(tmp_path / "sec" / "users.txt")
    assert write_security(tmp_path / "sec", [operator_subject()])  # fresh passwords each time
    assert client_security(str(files["operator"]))["usrpwd"]["password"] != auth["password"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"user": "x"}))
    with pytest.raises(SecurityError, match="bad.json: needs string fields user and password"):
        client_security(str(bad))
    with pytest.raises(SecurityError, match="cannot be read"):
        router_security(str(tmp_path / "missing.json"))


def test_no_credentials_means_an_open_bus(monkeypatch):
    monkeypatch.delenv(AUTH_ENV, raising=False)
    assert client_security() is None


def test_a_secured_sim_deployment_gives_every_service_its_credentials(tmp_path):
    d = load_deployment(resolve("sim", REPO), run_dir=tmp_path / "run", secure=True)
    assert d.security
    sec = tmp_path / "run" / "security"
    for p in d.programs:
        if p.service:
            assert p.environment[AUTH_ENV] == str(sec / f"{p.name}.json")
        elif p.name == "router":
            assert p.environment[ROUTER_ENV] == str(sec / "router.json")
    assert f'{AUTH_ENV}="{sec / "nav_r1.json"}"' in supervisord_conf(d)
    names = {s.name for s in deployment_subjects(d)}
    assert names == {p.name for p in d.programs if p.service} | {"operator", "viewer"}
    assert not load_deployment(resolve("sim", REPO), run_dir=tmp_path / "run2").security
