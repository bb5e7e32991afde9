"""Deployment files -> supervisord configs (no processes; tests/system/test_deploy_system.py
runs them)."""

from __future__ import annotations

import configparser
import shlex
import sys
from pathlib import Path

import pytest
import yaml

from shared.deploy import DeployError, load_deployment, resolve, supervisord_conf

REPO = Path(__file__).resolve().parents[2]


def test_sim_deployment_runs_router_then_recorder():
    d = load_deployment(resolve("sim", REPO))
    assert d.name == "sim" and d.root == REPO and d.endpoint == "tcp/127.0.0.1:7447"
    assert [p.name for p in d.programs][:2] == ["router", "recorder"]
    router, recorder = d.programs[0], d.programs[1]
    assert (
        "router --config deploy/zenoh/router.json5 --endpoint tcp/127.0.0.1:7447" in router.command
    )
    argv = shlex.split(recorder.command)
    assert argv[:3] == [sys.executable, "-m", "services.recorder"]
    assert argv[argv.index("--config") + 1] == "deploy/params/recorder.yaml"
    assert argv[argv.index("--output-dir") + 1] == str(REPO / "runs" / "sim" / "recordings")
    assert router.priority < recorder.priority


def _write(tmp_path, **over):
    raw = {
        "name": "t",
        "root": str(REPO),
        "endpoint": "tcp/127.0.0.1:7999",
        "building": "data/gdc/building.yaml",
        "robots": ["r1", "r2"],
        "use_sim_time": True,
        "programs": [
            {"name": "router", "command": "{liftnav} router --endpoint {endpoint}"},
            {"service": "recorder", "args": ["--output-dir", "{run_dir}/rec-{robot}"]},
            {"service": "nav", "args": ["--initial-pose", "{start}"]},
            {"service": "map_mux"},
        ],
        "vars": {"start": "2:200"},
    }
    raw.update(over)
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_per_robot_services_building_sim_time_and_conf(tmp_path):
    d = load_deployment(_write(tmp_path), run_dir=tmp_path / "run")
    names = [p.name for p in d.programs]
    assert names == ["router", "recorder_r1", "recorder_r2", "nav_r1", "nav_r2", "map_mux"]
    assert d.services == ["recorder", "nav", "map_mux"]
    argv = shlex.split(d.programs[2].command)
    assert argv[argv.index("--robot") + 1] == "r2" and "--use-sim-time" in argv
    assert "--building" not in argv  # the recorder's spec reads no building
    assert argv[-1] == str(tmp_path / "run" / "rec-r2")
    nav = shlex.split(d.programs[4].command)
    assert nav[nav.index("--building") + 1].endswith("data/gdc/building.yaml")
    assert nav[-2:] == ["--initial-pose", "2:200"]
    mux = shlex.split(d.programs[5].command)
    assert "--robot" not in mux and "--building" in mux  # one per building: no robot id
    conf = configparser.ConfigParser(interpolation=None)
    conf.read_string(supervisord_conf(d))
    # crashes are restarted; exit 2 (bad config) and 0 (stopped) are not
    assert conf["program:recorder_r1"]["autorestart"] == "unexpected"
    assert conf["program:recorder_r1"]["exitcodes"] == "0,2"
    assert conf["program:router"]["directory"] == str(REPO)
    assert conf["supervisorctl"]["serverurl"] == f"unix://{d.socket_path}"
    assert 'PYTHONUNBUFFERED="1"' in conf["program:router"]["environment"]
    assert 'OPENBLAS_NUM_THREADS="1"' in conf["program:recorder_r1"]["environment"]


def test_vars_override_and_unknown_vars_are_refused(tmp_path):
    d = load_deployment(_write(tmp_path), variables={"start": "3:500"})
    assert shlex.split(d.programs[3].command)[-1] == "3:500"
    with pytest.raises(DeployError, match="vars: no variable stat"):
        load_deployment(_write(tmp_path), variables={"stat": "3:500"})


def test_endpoint_override_reaches_every_program(tmp_path):
    d = load_deployment(_write(tmp_path), endpoint="tcp/127.0.0.1:1234")
    assert all("tcp/127.0.0.1:1234" in p.command for p in d.programs)


@pytest.mark.parametrize(
    ("over", "field"),
    [
        ({"programs": []}, "programs"),
        ({"programs": [{"service": "no_such_service"}]}, "programs[0].service"),
        ({"programs": [{"service": "nav", "needs_building": True}]}, "programs[0]"),
        ({"programs": [{"service": "nav", "args": ["{nope}"]}]}, "programs[0].args"),
        ({"programs": [{"command": "x"}]}, "programs[0].name"),
        ({"programs": [{"name": "a", "command": "{nope}"}]}, "programs[0].command"),
        ({"programs": [{"name": "a", "command": "x"}, {"name": "a", "command": "y"}]}, "programs"),
        ({"endpoint": "127.0.0.1:7447"}, "endpoint"),
        ({"robots": []}, "robots"),
        ({"building": "nowhere.yaml"}, "building"),
        ({"name": "a b"}, "name"),
    ],
)
def test_bad_deployment_names_the_field_and_a_fix(tmp_path, over, field):
    with pytest.raises(DeployError) as e:
        load_deployment(_write(tmp_path, **over))
    msg = str(e.value)
    assert f": {field}: " in msg and "fix:" in msg and "t.yaml" in msg


def test_missing_file_is_clear(tmp_path):
    with pytest.raises(DeployError, match="not found"):
        load_deployment(tmp_path / "nothing.yaml")
