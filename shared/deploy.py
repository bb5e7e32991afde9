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
      # python -m services.recorder --config deploy/params/recorder.yaml
      #   --robot r1 --endpoint ... [--building ...] [--use-sim-time]
      - service: recorder
        per_robot: false
        args: [--output-dir, "{run_dir}/recordings"]

A ``service:`` entry becomes ``{python} -m services.<service> --config deploy/params/<service>.yaml
--endpoint <endpoint>``, plus what the service's spec (``services/<service>/spec.py``) asks for:
``--robot <robot>`` for a per-robot service, ``--building`` when it reads the building,
``--use-sim-time`` when the deployment says so; one program per robot unless the spec or the
entry says ``per_robot: false``. A ``command:`` entry is run as written. Both take
``autorestart`` (default true), ``args``, ``environment``, ``priority`` and ``startsecs``.
Placeholders: {python} {liftnav} {endpoint} {building} {robot} {run_dir} {root} {name}, and the
names under ``vars:`` (defaults that ``liftnav up --var NAME=VALUE`` and the demo override).
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from shared.net import DEFAULT_ENDPOINT

# Every service's numpy/scipy math on one thread: OpenBLAS otherwise starts a thread per core
# that spins waiting for work, and on a 2-core robot computer the services then take the cores
# from each other (a program's own ``environment`` may set other values).
ONE_THREAD_MATH = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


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
    service: str = ""  # the service it runs ("" for a command)
    host: str = ""  # a fleet's host (shared.fleet_deploy): a supervisord group
    process: str = ""  # its name within the host
    robot: str = ""  # a per-robot service's robot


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
    variables: dict[str, str] = field(default_factory=dict)  # the vars given, beyond the file's
    security: bool = False  # credentials and access rules on the bus (shared.security)

    @property
    def services(self) -> list[str]:
        """The services this deployment runs (each once, in program order)."""
        return list(dict.fromkeys(p.service for p in self.programs if p.service))

    @property
    def conf_path(self) -> Path:
        return self.run_dir / "supervisord.conf"

    @property
    def socket_path(self) -> Path:
        p = self.run_dir / "supervisor.sock"
        if len(str(p)) < 90:
            return p
        # unix socket paths are limited to ~108 bytes: use a short stable name in the temp folder
        return (
            Path(tempfile.gettempdir())
            / f"liftnav-{hashlib.sha1(str(p).encode()).hexdigest()[:12]}.sock"
        )


def resolve(spec: str, root: Path | None = None) -> Path:
    """A deployment name (``sim`` -> ``deploy/sim.yaml``) or a path."""
    p = Path(spec)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    root = root or Path.cwd()
    return root / "deploy" / f"{spec}.yaml"


def load_deployment(
    path: str | Path,
    *,
    endpoint: str | None = None,
    run_dir: str | Path | None = None,
    variables: dict[str, str] | None = None,
    building: str | Path | None = None,
    secure: bool | None = None,
) -> Deployment:
    """A deployment file; ``variables`` override its ``vars:`` (the values of ``{placeholders}``),
    ``endpoint``, ``run_dir``, ``building`` and ``secure`` (its ``security:``) its own."""
    path = Path(path)
    raw = _read_yaml(path)
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name.replace("-", "").replace("_", "").isalnum():
        raise _bad(path, "name", f"invalid deployment name {name!r}", "letters, digits, '-' or '_'")
    root = (path.parent / str(raw.get("root", ".."))).resolve()
    ep = endpoint or raw.get("endpoint", DEFAULT_ENDPOINT)
    if not isinstance(ep, str) or not ep.startswith(("tcp/", "udp/", "tls/", "unixsock-stream/")):
        raise _bad(path, "endpoint", f"invalid zenoh endpoint {ep!r}", "e.g. tcp/127.0.0.1:7447")
    building = str(building) if building else (raw.get("building", "") or "")
    if building and not (root / building).exists():
        raise _bad(
            path,
            "building",
            f"{root / building} does not exist",
            "give the building.yaml path relative to root",
        )
    robots = raw.get("robots", ["r1"])
    if "hosts" not in raw and (
        not isinstance(robots, list)
        or not robots
        or not all(isinstance(r, str) and r for r in robots)
    ):
        raise _bad(
            path,
            "robots",
            f"must be a non-empty list of robot ids, got {robots!r}",
            "e.g. robots: [r1]",
        )
    sim_time = bool(raw.get("use_sim_time", False))
    rd = Path(run_dir) if run_dir else root / "runs" / name
    rd = rd.resolve()
    subst = {
        "python": sys.executable,
        "liftnav": f"{sys.executable} -m shared.cli",
        "endpoint": ep,
        "building": str(root / building) if building else "",
        "run_dir": str(rd),
        "root": str(root),
        "name": name,
        "robots": ",".join(robots) if isinstance(robots, list) else "",
    }
    _add_variables(path, raw.get("vars") or {}, variables or {}, subst)
    secure = bool(raw.get("security", False)) if secure is None else secure
    if "hosts" in raw:  # a fleet: a building host and one host per robot
        from shared.fleet_deploy import load_fleet

        port = int(endpoint.rsplit(":", 1)[1]) if endpoint else None
        return load_fleet(
            path, raw, root, building, sim_time, subst, variables or {}, rd, port, secure
        )
    programs = _programs(path, raw.get("programs"), root, ep, building, robots, sim_time, subst)
    if secure:
        from shared.security import secure_programs

        programs = secure_programs(programs, rd)
    return Deployment(
        name,
        path,
        root,
        ep,
        building,
        tuple(robots),
        sim_time,
        tuple(programs),
        rd,
        dict(variables or {}),
        secure,
    )


def _bad(path: Path, fld: str, msg: str, fix: str) -> DeployError:
    return DeployError(f"{path}: {fld}: {msg} (fix: {fix})")


def _read_yaml(path: Path) -> dict:
    """The top-level mapping of a deployment file."""
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise _bad(
            path,
            "-",
            "deployment file not found",
            "name one under deploy/ (e.g. sim) or give a path",
        ) from None
    except yaml.YAMLError as exc:
        raise _bad(
            path, "-", f"not valid YAML: {str(exc).splitlines()[0]}", "fix the YAML syntax"
        ) from None
    if not isinstance(raw, dict):
        raise _bad(path, "-", "top level is not a mapping", "see shared/deploy.py for the format")
    return raw


def _add_variables(path: Path, declared: object, variables: dict[str, str], subst: dict) -> None:
    """The ``vars:`` of the file, overridden by ``variables``, into the placeholders ``subst``."""
    if not isinstance(declared, dict):
        raise _bad(
            path, "vars", "must be a mapping of names to values", "e.g. vars: {start: '2:200'}"
        )
    unknown = sorted(set(variables) - set(declared))
    if unknown:
        raise _bad(
            path,
            "vars",
            f"no variable {', '.join(unknown)} in this deployment",
            f"use one of {', '.join(sorted(declared)) or '(none declared)'}",
        )
    for k, v in {**declared, **variables}.items():
        subst[str(k)] = (
            str(v).format(**subst)
            if isinstance(v, str)
            else str(v).lower()
            if isinstance(v, bool)
            else str(v)
        )


def _programs(
    path: Path,
    entries: object,
    root: Path,
    ep: str,
    building: str,
    robots: list[str],
    sim_time: bool,
    subst: dict,
) -> list[Program]:
    """The programs of a single-host deployment's ``programs:`` list, names unique."""
    if not isinstance(entries, list) or not entries:
        raise _bad(
            path, "programs", "missing or empty", "list the programs to run (router, recorder, ...)"
        )
    programs: list[Program] = []
    for i, e in enumerate(entries):
        where = f"programs[{i}]"
        common = _entry_common(path, e, where)
        try:
            if "service" in e:
                programs += _service_programs(
                    e, where, root, ep, building, robots, sim_time, subst, common
                )
            else:
                programs.append(_command_program(e, where, robots, subst, common))
        except DeployError as exc:
            raise DeployError(f"{path}: {exc}") from None
        except (KeyError, IndexError) as exc:
            raise _bad(
                path,
                f"{where}.{'args' if 'service' in e else 'command'}",
                f"unknown placeholder {exc}",
                "use {python} {liftnav} {endpoint} {building} {robot} {run_dir} {root} {name} "
                "or a name under `vars:`",
            ) from None
    names = [p.name for p in programs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _bad(
            path,
            "programs",
            f"duplicate program names {sorted(dup)}",
            "give each entry its own name",
        )
    return programs


def _entry_common(path: Path, e: object, where: str) -> dict:
    """The fields every ``programs:`` entry may take, after checking its shape."""
    if not isinstance(e, dict) or ("service" in e) == ("command" in e):
        raise _bad(
            path,
            where,
            "needs exactly one of `service:` or `command:`",
            "e.g. {service: recorder} or {name: router, command: ...}",
        )
    extra = sorted(set(e) - _ENTRY_KEYS)
    if extra:
        raise _bad(
            path,
            where,
            f"unknown field(s) {', '.join(extra)}",
            f"use {', '.join(sorted(_ENTRY_KEYS))}",
        )
    if not isinstance(e.get("args", []), list):
        raise _bad(
            path,
            f"{where}.args",
            "must be a list",
            "e.g. args: [--output-dir, '{run_dir}/recordings']",
        )
    env = {str(k): str(v) for k, v in (e.get("environment") or {}).items()}
    return {
        "autorestart": bool(e.get("autorestart", True)),
        "priority": int(e.get("priority", 100)),
        "startsecs": int(e.get("startsecs", 1)),
        "environment": env,
    }


_ENTRY_KEYS = {
    "service",
    "command",
    "name",
    "config",
    "per_robot",
    "args",
    "environment",
    "priority",
    "startsecs",
    "autorestart",
}


def _service_programs(
    e: dict,
    where: str,
    root: Path,
    ep: str,
    building: str,
    robots: list[str],
    sim_time: bool,
    subst: dict,
    common: dict,
) -> list[Program]:
    """The programs of a ``service:`` entry: what to pass comes from the service's spec."""
    from shared.service import load_object

    svc = str(e["service"])
    if not (root / "services" / svc / "spec.py").is_file():
        raise DeployError(
            f"{where}.service: no service services/{svc} (with a spec.py) under {root} "
            "(fix: name a folder of services/)"
        )
    spec = load_object(f"services.{svc}.spec:SPEC")
    params = e.get("config", f"deploy/params/{svc}.yaml")
    per_robot = bool(e.get("per_robot", spec.per_robot))
    if spec.building == "required" and not building:
        raise DeployError(f"{where}: {svc} needs a building (fix: add `building:` at the top)")
    out = []
    for robot in robots if per_robot else robots[:1]:
        cmd = [sys.executable, "-m", f"services.{svc}", "--config", str(params), "--endpoint", ep]
        if spec.per_robot:
            cmd += ["--robot", robot]
        if building and spec.building != "none":
            cmd += ["--building", subst["building"]]
        if sim_time:
            cmd.append("--use-sim-time")
        cmd += [str(a).format(robot=robot, **subst) for a in e.get("args", [])]
        name = str(e.get("name", svc)) + (f"_{robot}" if per_robot else "")
        out.append(
            Program(
                name,
                shlex.join(cmd),
                service=svc,
                robot=robot if spec.per_robot else "",
                **common,
            )
        )
    return out


def _command_program(e: dict, where: str, robots: list[str], subst: dict, common: dict) -> Program:
    name = e.get("name")
    if not isinstance(name, str) or not name:
        raise DeployError(f"{where}.name: a `command:` entry needs a name (fix: e.g. name: router)")
    cmd = str(e["command"]).format(robot=robots[0], **subst)
    cmd += "".join(
        " " + shlex.quote(str(a).format(robot=robots[0], **subst)) for a in e.get("args", [])
    )
    return Program(name, cmd, **common)


def supervisord_conf(d: Deployment) -> str:
    """The supervisord config of a deployment (written to runs/<name>/supervisord.conf). Exit
    status 0 (stopped) and 2 (bad config, building or flags: a restart cannot help) are
    expected; any other exit is restarted."""
    logs = d.run_dir / "logs"
    lines = [
        "; generated by `liftnav up` from " + str(d.file) + " -- edit that file, not this one",
        "[unix_http_server]",
        f"file={d.socket_path}",
        "chmod=0700",
        "",
        "[supervisord]",
        f"logfile={logs / 'supervisord.log'}",
        f"pidfile={d.run_dir / 'supervisord.pid'}",
        f"childlogdir={logs}",
        f"directory={d.root}",
        "nodaemon=false",
        "loglevel=info",
        "",
        "[rpcinterface:supervisor]",
        "supervisor.rpcinterface_factory = supervisor.rpcinterface:make_main_rpcinterface",
        "",
        "[supervisorctl]",
        f"serverurl=unix://{d.socket_path}",
        "",
    ]
    for p in d.programs:
        env = {"PYTHONUNBUFFERED": "1", **ONE_THREAD_MATH, **p.environment}
        lines += [
            f"[program:{p.name}]",
            f"command={p.command}",
            f"directory={d.root}",
            "autostart=true",
            f"autorestart={'unexpected' if p.autorestart else 'false'}",
            "exitcodes=0,2",
            f"startsecs={p.startsecs}",
            "startretries=1000",
            f"priority={p.priority}",
            "stopsignal=TERM",
            "stopwaitsecs=10",
            "stopasgroup=true",
            "killasgroup=true",
            "redirect_stderr=true",
            f"stdout_logfile={logs / (p.name + '.log')}",
            "stdout_logfile_maxbytes=10MB",
            "stdout_logfile_backups=2",
            "environment=" + ",".join(f'{k}="{v}"' for k, v in env.items()),
            *([f"process_name={p.process}"] if p.host else []),
            "",
        ]
    from shared.fleet_deploy import group_lines

    return "\n".join(lines + group_lines(d.programs))


# ----------------------------------------------------------------------------------------------
def ctl(d: Deployment, *args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "supervisor.supervisorctl", "-c", str(d.conf_path), *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def program_states(d: Deployment) -> dict[str, tuple[str, int]] | None:
    """{program: (STATE, pid)} from supervisorctl, or None when supervisord is not running."""
    if not d.conf_path.exists():
        return None
    r = ctl(d, "status")
    if (
        "refused connection" in r.stdout + r.stderr
        or "no such file" in (r.stdout + r.stderr).lower()
    ):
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
        raise DeployError(
            f"deployment {d.name!r} is already up (run dir {d.run_dir}); "
            f"`liftnav down {d.name}` first"
        )
    (d.run_dir / "logs").mkdir(parents=True, exist_ok=True)
    shutil.rmtree(
        d.run_dir / "state", ignore_errors=True
    )  # a new deployment resumes no old mission
    if d.security:
        from shared.security import deployment_routers, deployment_subjects, write_security

        routers = deployment_routers(d)  # one: user-password; a fleet's: also mutual TLS
        tls = routers.get("router") if d.endpoint.startswith("tls/") else None
        write_security(d.run_dir / "security", deployment_subjects(d), tls, routers)
    d.conf_path.write_text(supervisord_conf(d))
    (d.run_dir / "deployment.json").write_text(
        json.dumps(
            {
                "file": str(d.file),
                "endpoint": d.endpoint,
                "run_dir": str(d.run_dir),
                "building": d.building,
                "variables": d.variables,
                "security": d.security,
            }
        )
    )
    r = subprocess.run(
        [sys.executable, "-m", "supervisor.supervisord", "-c", str(d.conf_path)],
        capture_output=True,
        text=True,
        cwd=d.root,
        timeout=30,
    )
    if r.returncode != 0:
        raise DeployError(
            f"supervisord did not start: {(r.stderr or r.stdout).strip().splitlines()[-1:]}"
        )
    end = time.monotonic() + wait_s
    states: dict[str, tuple[str, int]] | None = None
    while time.monotonic() < end:
        states = program_states(d)
        if (
            states
            and len(states) == len(d.programs)
            and all(s == "RUNNING" for s, _ in states.values())
        ):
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
    return load_deployment(
        info["file"],
        endpoint=info["endpoint"],
        run_dir=info["run_dir"],
        variables=info.get("variables"),
        building=info.get("building") or None,
        secure=info.get("security"),
    )
