"""A fleet deployment: hosts, as a fleet is laid out (``deploy/fleet.yaml``).

A deployment file with ``hosts:`` describes one building host and one host per robot, each
with its own zenoh router on its own address, the robots' routers linked to the building's
(zenoh's own router mesh, no broker of ours); on one machine every host binds its own
loopback address (127.0.0.2, 127.0.0.3, ...), so the traffic goes between routers exactly as
it would between machines::

    robots: {count: 3}                 # r1 r2 r3 (or a list of ids)
    port: 7450                         # every host's router listens on <address>:<port>
    hosts:
      building:
        address: 127.0.0.2
        programs: [...]                # router, recorder, hw_bridge, map_mux: as deploy/sim.yaml's
      robot:                           # one host per robot, the n-th (from 0) at address + n
        address: 127.0.0.3
        programs: [...]                # router (connected to the building's), recorder, services

Programs are written as in ``shared.deploy`` (``service:`` or ``command:``); a service on a
robot host is run for that host's robot; placeholders add ``{host}``, ``{address}``,
``{building_endpoint}``, ``{robots}`` and ``{robot_endpoints}`` (comma-separated, for the
simulator), ``{link_endpoint}`` (the robot host's end of its link to the building, used when
the link goes through a relay program). Under supervisord each host is a group
(``r1:nav``, ``building:map_mux``), which ``liftnav status`` lists host by host.
"""

from __future__ import annotations

import ipaddress
from dataclasses import replace
from pathlib import Path

from shared.deploy import (
    _ENTRY_KEYS,
    DeployError,
    Deployment,
    Program,
    _command_program,
    _service_programs,
)

HOST_KEYS = {"address", "programs"}


def fleet_robots(raw: object, bad) -> list[str]:
    """``robots:`` as a list of ids or ``{count: N, prefix: r}``."""
    if isinstance(raw, dict):
        n, prefix = raw.get("count"), raw.get("prefix", "r")
        if not isinstance(n, int) or not 1 <= n <= 200:
            raise bad(
                "robots.count",
                f"must be a whole number 1 .. 200, got {n!r}",
                "e.g. robots: {count: 3}",
            )
        return [f"{prefix}{i + 1}" for i in range(n)]
    if not isinstance(raw, list) or not raw or not all(isinstance(r, str) and r for r in raw):
        raise bad(
            "robots",
            f"must be a list of robot ids or {{count: N}}, got {raw!r}",
            "e.g. robots: {count: 3}",
        )
    return list(raw)


def host_address(hosts: dict, name: str, offset: int, bad) -> str:
    spec = hosts.get(name)
    if not isinstance(spec, dict) or "programs" not in spec:
        raise bad(
            f"hosts.{name}",
            "missing, or has no programs",
            f"add hosts.{name} with address and programs",
        )
    extra = sorted(set(spec) - HOST_KEYS)
    if extra:
        raise bad(
            f"hosts.{name}", f"unknown field(s) {', '.join(extra)}", "use address and programs"
        )
    try:
        addr = ipaddress.IPv4Address(str(spec.get("address", "127.0.0.2"))) + offset
    except (ValueError, ipaddress.AddressValueError):
        raise bad(
            f"hosts.{name}.address",
            f"not an IPv4 address: {spec.get('address')!r}",
            "e.g. 127.0.0.3",
        ) from None
    if not addr.is_loopback and not addr.is_private:
        raise bad(
            f"hosts.{name}.address",
            f"{addr} is neither loopback nor private",
            "use 127.0.0.x on one machine",
        )
    return str(addr)


def load_fleet(
    path: Path,
    raw: dict,
    root: Path,
    building: str,
    sim_time: bool,
    subst: dict,
    variables: dict,
    run_dir: Path,
    port_override: int | None = None,
    secure: bool = False,
) -> Deployment:
    """The ``hosts:`` form of a deployment file (called by ``shared.deploy.load_deployment``);
    ``secure``: every listener and link on mutual TLS, every client with credentials, every
    router with the access rules (``shared.security``)."""

    def bad(fld: str, msg: str, fix: str) -> DeployError:
        return DeployError(f"{path}: {fld}: {msg} (fix: {fix})")

    robots = fleet_robots(raw.get("robots"), bad)
    port = port_override or raw.get("port", 7450)
    if not isinstance(port, int) or not 1024 <= port <= 65000:
        raise bad("port", f"must be a port number 1024 .. 65000, got {port!r}", "e.g. port: 7450")
    hosts, b_addr, r_addrs = _hosts(raw.get("hosts"), robots, bad)
    scheme = "tls" if secure else "tcp"
    b_ep = f"{scheme}/{b_addr}:{port}"
    r_eps = [f"{scheme}/{a}:{port}" for a in r_addrs]
    common_subst = {
        **subst,
        "building_endpoint": b_ep,
        "robots": ",".join(robots),
        "robot_endpoints": ",".join(r_eps),
    }
    programs: list[Program] = []
    starts = _starts(subst, robots, bad)
    # a per-robot service on the building host (its recorder) is that host's own:
    # instance "building"
    layout = [("building", b_addr, b_ep, ["building"], "")] + [
        (r, a, e, [r], r) for r, a, e in zip(robots, r_addrs, r_eps, strict=True)
    ]
    for host, addr, ep, host_robots, robot in layout:
        hs = {**common_subst, "endpoint": ep, "host": host, "address": addr}
        hs["link_endpoint"] = f"{scheme}/{addr}:{port + 1}"
        if robot and starts:
            hs["start"] = starts[robots.index(robot)]
            hs["start_floor"] = hs["start"].split(":")[0]
        entries = hosts["building" if not robot else "robot"]["programs"]
        programs += _host_programs(
            entries,
            f"hosts.{'robot' if robot else 'building'}",
            host,
            ep,
            root,
            building,
            host_robots,
            sim_time,
            hs,
            bad,
            path,
        )
    _check_unique_names(programs, bad)
    if secure:
        from shared.security import secure_programs

        programs = secure_programs(programs, run_dir)
    return Deployment(
        str(raw.get("name", path.stem)),
        path,
        root,
        b_ep,
        building,
        tuple(robots),
        sim_time,
        tuple(programs),
        run_dir,
        dict(variables or {}),
        secure,
    )


def _check_unique_names(programs: list[Program], bad) -> None:
    names = [p.name for p in programs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise bad(
            "hosts", f"duplicate program names {dup}", "give each entry of a host its own name"
        )


def _hosts(hosts: object, robots: list[str], bad) -> tuple[dict, str, list[str]]:
    """The ``hosts:`` mapping, the building host's address and one address per robot."""
    if not isinstance(hosts, dict) or set(hosts) != {"building", "robot"}:
        raise bad("hosts", "must have exactly `building` and `robot`", "see deploy/fleet.yaml")
    b_addr = host_address(hosts, "building", 0, bad)
    r_addrs = [host_address(hosts, "robot", i, bad) for i in range(len(robots))]
    if b_addr in r_addrs:
        raise bad(
            "hosts.robot.address",
            f"robot hosts overlap the building's address {b_addr}",
            "give the robots addresses after the building's",
        )
    return hosts, b_addr, r_addrs


def _starts(subst: dict, robots: list[str], bad) -> list[str]:
    """The ``starts`` variable (``FLOOR:LOCATION,...``) as one start per robot, or none."""
    starts = [x.strip() for x in subst.get("starts", "").split(",") if x.strip()]
    if starts and len(starts) != len(robots):
        raise bad(
            "vars.starts",
            f"{len(starts)} starts for {len(robots)} robots",
            "give one FLOOR:LOCATION per robot",
        )
    return starts


def _host_programs(
    entries: object,
    where: str,
    host: str,
    ep: str,
    root: Path,
    building: str,
    robots: list[str],
    sim_time: bool,
    subst: dict,
    bad,
    path: Path,
) -> list[Program]:
    if not isinstance(entries, list) or not entries:
        raise bad(
            f"{where}.programs", "missing or empty", "list the host's programs (router, services)"
        )
    out = []
    for i, e in enumerate(entries):
        w = f"{where}.programs[{i}]"
        if not isinstance(e, dict) or ("service" in e) == ("command" in e):
            raise bad(w, "needs exactly one of `service:` or `command:`", "e.g. {service: nav}")
        extra = sorted(set(e) - _ENTRY_KEYS)
        if extra:
            raise bad(
                w, f"unknown field(s) {', '.join(extra)}", f"use {', '.join(sorted(_ENTRY_KEYS))}"
            )
        env = {str(k): str(v) for k, v in (e.get("environment") or {}).items()}
        common = {
            "autorestart": bool(e.get("autorestart", True)),
            "priority": int(e.get("priority", 100)),
            "startsecs": int(e.get("startsecs", 1)),
            "environment": env,
        }
        try:
            if "service" in e:
                made = _service_programs(
                    {**e, "per_robot": False},
                    w,
                    root,
                    ep,
                    building,
                    robots,
                    sim_time,
                    subst,
                    common,
                )
            else:
                made = [_command_program(e, w, robots, subst, common)]
        except DeployError as exc:
            raise DeployError(f"{path}: {exc}") from None
        except (KeyError, IndexError) as exc:
            raise bad(
                w,
                f"unknown placeholder {exc}",
                "use the placeholders of shared/fleet_deploy.py or a name under `vars:`",
            ) from None
        for p in made:
            process = str(e.get("name", e.get("service", p.name)))
            out.append(replace(p, name=f"{host}_{process}", host=host, process=process))
    return out


def group_lines(programs: tuple[Program, ...]) -> list[str]:
    """supervisord ``[group:<host>]`` sections: each host's programs show as ``<host>:<name>``."""
    hosts: dict[str, list[str]] = {}
    for p in programs:
        if p.host:
            hosts.setdefault(p.host, []).append(p.name)
    lines = []
    for host, names in hosts.items():
        lines += [f"[group:{host}]", f"programs={','.join(names)}", ""]
    return lines
