"""Deployments: a small YAML file (``deploy/sim.yaml``) -> a supervisord config, and the
``liftnav up | down | status`` plumbing around supervisord / supervisorctl.

A deployment file::

    name: sim                                  # run state goes to runs/<name>/ (gitignored)
    root: ..                                   # programs run here (relative to this file)
    endpoint: tcp/127.0.0.1:7447               # the router every service connects to
    building: data/gdc/building.yaml           # relative to root; passed as --building where needed
    robots: [r1]
    use_sim_time: false                        # adds --use-sim-time to every service
    programs:
      - name: router
        command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint}"
      - service: recorder                      # python -m services.recorder --config deploy/params/recorder.yaml
        per_robot: false                       #   --robot r1 --endpoint ... [--building ...] [--use-sim-time]
        args: [--output-dir, "{run_dir}/recordings"]

A ``service:`` entry becomes ``{python} -m services.<service> --config deploy/params/<service>.yaml
--robot <robot> --endpoint <endpoint>`` (+ ``--building`` when ``needs_building: true``), one
program per robot unless ``per_robot: false``. A ``command:`` entry is run as written. Both take
``autorestart`` (default true), ``args``, ``environment``, ``priority`` and ``startsecs``.
Placeholders: {python} {liftnav} {endpoint} {building} {robot} {run_dir} {root} {name}.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from shared.bus import DEFAULT_ENDPOINT


class DeployError(ValueError):
    """A deployment file that cannot be used; names the file, the field and a fix."""


@dataclass(frozen=True)
class Program:
    name: str
    command: str
    autorestart: bool = True
    priority: int = 100
    startsecs: int = 1
    environment: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Deployment:
    name: str
    file: Path
    root: Path
    endpoint: str
    building: str
    robots: tuple[str, ...]
    use_sim_time: bool
    programs: tuple[Program, ...]
    run_dir: Path

    @property
    def conf_path(self) -> Path:
        return self.run_dir / "supervisord.conf"

    @property
    def socket_path(self) -> Path:
        p = self.run_dir / "supervisor.sock"
        if len(str(p)) < 90:
            return p
        # unix socket paths are limited to ~108 bytes: use a short stable name in the temp folder
        return Path(tempfile.gettempdir()) / f"liftnav-{hashlib.sha1(str(p).encode()).hexdigest()[:12]}.sock"


def resolve(spec: str, root: Path | None = None) -> Path:
    """A deployment name (``sim`` -> ``deploy/sim.yaml``) or a path."""
    p = Path(spec)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    root = root or Path.cwd()
    return root / "deploy" / f"{spec}.yaml"


def load_deployment(path: str | Path, *, endpoint: str | None = None, run_dir: str | Path | None = None) -> Deployment:
    path = Path(path)

    def bad(fld: str, msg: str, fix: str) -> DeployError:
        return DeployError(f"{path}: {fld}: {msg} (fix: {fix})")

    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise bad("-", "deployment file not found", "name one under deploy/ (e.g. sim) or give a path") from None
    except yaml.YAMLError as exc:
        raise bad("-", f"not valid YAML: {str(exc).splitlines()[0]}", "fix the YAML syntax") from None
    if not isinstance(raw, dict):
        raise bad("-", "top level is not a mapping", "see shared/deploy.py for the format")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name.replace("-", "").replace("_", "").isalnum():
        raise bad("name", f"invalid deployment name {name!r}", "letters, digits, '-' or '_'")
    root = (path.parent / str(raw.get("root", ".."))).resolve()
    ep = endpoint or raw.get("endpoint", DEFAULT_ENDPOINT)
    if not isinstance(ep, str) or not ep.startswith(("tcp/", "udp/", "unixsock-stream/")):
        raise bad("endpoint", f"invalid zenoh endpoint {ep!r}", "e.g. tcp/127.0.0.1:7447")
    building = raw.get("building", "") or ""
    if building and not (root / building).exists():
        raise bad("building", f"{root / building} does not exist", "give the building.yaml path relative to root")
    robots = raw.get("robots", ["r1"])
    if not isinstance(robots, list) or not robots or not all(isinstance(r, str) and r for r in robots):
        raise bad("robots", f"must be a non-empty list of robot ids, got {robots!r}", "e.g. robots: [r1]")
    sim_time = bool(raw.get("use_sim_time", False))
    rd = Path(run_dir) if run_dir else root / "runs" / name
    rd = rd.resolve()
    subst = {"python": sys.executable, "liftnav": f"{sys.executable} -m shared.cli", "endpoint": ep,
             "building": str(root / building) if building else "", "run_dir": str(rd), "root": str(root), "name": name}
    programs: list[Program] = []
    entries = raw.get("programs")
    if not isinstance(entries, list) or not entries:
        raise bad("programs", "missing or empty", "list the programs to run (router, recorder, ...)")
    for i, e in enumerate(entries):
        where = f"programs[{i}]"
        if not isinstance(e, dict) or ("service" in e) == ("command" in e):
            raise bad(where, "needs exactly one of `service:` or `command:`", "e.g. {service: recorder} or {name: router, command: ...}")
        args = e.get("args", [])
        if not isinstance(args, list):
            raise bad(f"{where}.args", "must be a list", "e.g. args: [--output-dir, '{run_dir}/recordings']")
        env = {str(k): str(v) for k, v in (e.get("environment") or {}).items()}
        common = {"autorestart": bool(e.get("autorestart", True)), "priority": int(e.get("priority", 100)),
                  "startsecs": int(e.get("startsecs", 1)), "environment": env}
        if "service" in e:
            svc = str(e["service"])
            if not (root / "services" / svc).is_dir():
                raise bad(f"{where}.service", f"no package services/{svc} under {root}", "name a folder of services/")
            params = e.get("config", f"deploy/params/{svc}.yaml")
            targets = robots if e.get("per_robot", True) else robots[:1]
            for robot in targets:
                cmd = [sys.executable, "-m", f"services.{svc}", "--config", str(params), "--robot", robot, "--endpoint", ep]
                if e.get("needs_building", False):
                    if not building:
                        raise bad(f"{where}.needs_building", "the deployment has no building", "add `building:` at the top")
                    cmd += ["--building", subst["building"]]
                if sim_time:
                    cmd.append("--use-sim-time")
                cmd += [str(a).format(robot=robot, **subst) for a in args]
                pname = str(e.get("name", svc)) + (f"_{robot}" if e.get("per_robot", True) else "")
                programs.append(Program(pname, shlex.join(cmd), **common))
        else:
            pname = e.get("name")
            if not isinstance(pname, str) or not pname:
                raise bad(f"{where}.name", "a `command:` entry needs a name", "e.g. name: router")
            try:
                cmd = str(e["command"]).format(robot=robots[0], **subst)
            except (KeyError, IndexError) as exc:
                raise bad(f"{where}.command", f"unknown placeholder {exc}", "use {python} {liftnav} {endpoint} {building} {robot} {run_dir} {root} {name}") from None
            cmd += "".join(" " + shlex.quote(str(a).format(robot=robots[0], **subst)) for a in args)
            programs.append(Program(pname, cmd, **common))
    names = [p.name for p in programs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise bad("programs", f"duplicate program names {sorted(dup)}", "give each entry its own name")
    return Deployment(name, path, root, ep, building, tuple(robots), sim_time, tuple(programs), rd)


def supervisord_conf(d: Deployment) -> str:
    """The supervisord config of a deployment (written to runs/<name>/supervisord.conf)."""
    logs = d.run_dir / "logs"
    lines = [
        "; generated by `liftnav up` from " + str(d.file) + " -- edit that file, not this one",
        "[unix_http_server]", f"file={d.socket_path}", "chmod=0700", "",
        "[supervisord]", f"logfile={logs / 'supervisord.log'}", f"pidfile={d.run_dir / 'supervisord.pid'}",
        f"childlogdir={logs}", f"directory={d.root}", "nodaemon=false", "loglevel=info", "",
        "[rpcinterface:supervisor]", "supervisor.rpcinterface_factory = supervisor.rpcinterface:make_main_rpcinterface", "",
        "[supervisorctl]", f"serverurl=unix://{d.socket_path}", "",
    ]
    for p in d.programs:
        env = {"PYTHONUNBUFFERED": "1", **p.environment}
        lines += [
            f"[program:{p.name}]", f"command={p.command}", f"directory={d.root}", "autostart=true",
            f"autorestart={'true' if p.autorestart else 'false'}", f"startsecs={p.startsecs}", "startretries=1000",
            f"priority={p.priority}", "stopsignal=TERM", "stopwaitsecs=10", "stopasgroup=true", "killasgroup=true",
            "redirect_stderr=true", f"stdout_logfile={logs / (p.name + '.log')}", "stdout_logfile_maxbytes=10MB",
            "stdout_logfile_backups=2",
            "environment=" + ",".join(f'{k}="{v}"' for k, v in env.items()), "",
        ]
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
def ctl(d: Deployment, *args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "supervisor.supervisorctl", "-c", str(d.conf_path), *args],
                          capture_output=True, text=True, timeout=timeout_s)


def program_states(d: Deployment) -> dict[str, tuple[str, int]] | None:
    """{program: (STATE, pid)} from supervisorctl, or None when supervisord is not running."""
    if not d.conf_path.exists():
        return None
    r = ctl(d, "status")
    if "refused connection" in r.stdout + r.stderr or "no such file" in (r.stdout + r.stderr).lower():
        return None
    out = {}
    for line in r.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2:
            pid = 0
            if "pid" in parts:
                try:
                    pid = int(parts[parts.index("pid") + 1].rstrip(","))
                except (ValueError, IndexError):
                    pid = 0
            out[parts[0]] = (parts[1], pid)
    return out


def up(d: Deployment, wait_s: float = 30.0) -> dict[str, tuple[str, int]]:
    """Write the config, start supervisord (daemonized), wait until every program is RUNNING."""
    if program_states(d) is not None:
        raise DeployError(f"deployment {d.name!r} is already up (run dir {d.run_dir}); `liftnav down {d.name}` first")
    (d.run_dir / "logs").mkdir(parents=True, exist_ok=True)
    d.conf_path.write_text(supervisord_conf(d))
    (d.run_dir / "deployment.json").write_text(json.dumps({"file": str(d.file), "endpoint": d.endpoint, "run_dir": str(d.run_dir)}))
    r = subprocess.run([sys.executable, "-m", "supervisor.supervisord", "-c", str(d.conf_path)], capture_output=True, text=True, cwd=d.root, timeout=30)
    if r.returncode != 0:
        raise DeployError(f"supervisord did not start: {(r.stderr or r.stdout).strip().splitlines()[-1:]}")
    end = time.monotonic() + wait_s
    states: dict[str, tuple[str, int]] | None = None
    while time.monotonic() < end:
        states = program_states(d)
        if states and len(states) == len(d.programs) and all(s == "RUNNING" for s, _ in states.values()):
            return states
        time.sleep(0.3)
    return states or {}


def down(d: Deployment, wait_s: float = 30.0) -> bool:
    """Stop every program and supervisord; False when it was not running."""
    if program_states(d) is None:
        return False
    pidfile = d.run_dir / "supervisord.pid"
    pid = int(pidfile.read_text()) if pidfile.exists() else 0
    ctl(d, "shutdown")
    end = time.monotonic() + wait_s
    while pid and time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    return True


def running_deployment(run_dir: Path) -> Deployment | None:
    """The deployment started with this run folder (from its deployment.json), if any."""
    meta = run_dir / "deployment.json"
    if not meta.exists():
        return None
    info = json.loads(meta.read_text())
    return load_deployment(info["file"], endpoint=info["endpoint"], run_dir=info["run_dir"])
