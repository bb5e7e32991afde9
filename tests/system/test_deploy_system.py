"""A real supervisord: `liftnav up` brings router + recorder up, a SIGKILLed program comes back,
`liftnav status` shows both supervisord's view and the live services' Health, `liftnav down`
stops."""

from __future__ import annotations

import os
import signal
import time

import pytest
import yaml

from shared.cli import main as liftnav
from shared.deploy import load_deployment, program_states
from tests.conftest import REPO, free_port

pytestmark = pytest.mark.system


def _router_and_recorder(tmp_path, name: str):
    """deploy/sim.yaml cut down to its router and recorder on a free port: (file, endpoint)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    spec = yaml.safe_load((REPO / "deploy" / "sim.yaml").read_text())
    spec.update(name=name, root=str(REPO), endpoint=endpoint)
    spec["programs"] = [
        p for p in spec["programs"] if p.get("name") == "router" or p.get("service") == "recorder"
    ]
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path, endpoint


def test_up_restart_status_down(tmp_path, capsys):
    path, _ = _router_and_recorder(tmp_path, "systest")
    run_dir = tmp_path / "run"
    d = load_deployment(path, run_dir=run_dir)
    try:
        assert liftnav(["up", str(path), "--run-dir", str(run_dir)]) == 0
        states = program_states(d)
        assert set(states) == {"router", "recorder"} and all(
            s == "RUNNING" for s, _ in states.values()
        )
        old_pid = states["recorder"][1]
        os.kill(old_pid, signal.SIGKILL)  # a crash
        end = time.monotonic() + 30
        while time.monotonic() < end:
            st = program_states(d)["recorder"]
            if st[0] == "RUNNING" and st[1] not in (0, old_pid):
                break
            time.sleep(0.3)
        assert st[0] == "RUNNING" and st[1] != old_pid, f"recorder not restarted: {st}"
        capsys.readouterr()
        time.sleep(2.0)  # the restarted recorder connects and sends Health
        rc = liftnav(["status", str(path), "--run-dir", str(run_dir), "--wait-s", "1.5"])
        out = capsys.readouterr().out
        assert rc == 0, out + (run_dir / "logs" / "router.log").read_text()[-2000:]
        assert "router" in out and "RUNNING" in out
        row = next(line for line in out.splitlines() if line.startswith("recorder"))
        assert row.split()[:3] == ["recorder", "r1", "yes"]
        assert (
            liftnav(["up", str(path), "--run-dir", str(run_dir)]) == 2
        )  # already up: one-line error
    finally:
        liftnav(["down", str(path), "--run-dir", str(run_dir)])
    assert program_states(d) is None
    assert list((run_dir / "recordings").glob("*.mcap"))  # both recorder runs wrote files
    assert (run_dir / "logs" / "recorder.log").exists()


def test_a_secured_deployment_lets_its_services_and_the_operator_in_and_no_one_else(
    tmp_path, capsys
):
    """`liftnav up --secure`: the recorder connects with its credentials and records, `liftnav
    status` (the operator) sees its Health, a client without credentials is refused."""
    from shared.bus import BusError, ZenohBus

    path, endpoint = _router_and_recorder(tmp_path, "secured")
    run_dir = tmp_path / "run"
    try:
        assert liftnav(["up", str(path), "--run-dir", str(run_dir), "--secure"]) == 0
        assert (run_dir / "security" / "recorder.json").exists()
        capsys.readouterr()
        end, row = time.monotonic() + 20, ""
        while time.monotonic() < end and not row.startswith("recorder"):
            liftnav(["status", str(path), "--run-dir", str(run_dir), "--wait-s", "1.5"])
            out = capsys.readouterr().out
            row = next((ln for ln in out.splitlines() if ln.startswith("recorder")), "")
        assert row.split()[:3] == ["recorder", "r1", "yes"], out
        os.environ.pop("LIFTNAV_ZENOH_AUTH", None)
        with pytest.raises(BusError):
            ZenohBus.connect(endpoint, wait_s=1.0)
    finally:
        liftnav(["down", str(path), "--run-dir", str(run_dir)])
    assert "authenticated clients" in (run_dir / "logs" / "router.log").read_text()
