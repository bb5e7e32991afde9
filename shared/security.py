"""Bus security made from the services' declared ports: credentials per service and the
routers' access-control list (zenoh's user-password authentication and ACL), and in a fleet
mutual TLS on every link (``shared.security_tls``).

A deployment with ``security: true`` gets, from ``liftnav up`` (``write_security``), in
``<run_dir>/security/`` (the folder 0700, every secret 0600):

- ``users.txt``: the routers' dictionary, one ``user:password`` per line;
- ``<subject>.json``: a client's credentials ``{"user", "password"[, "tls"]}``; a client opens
  its session with the file ``LIFTNAV_ZENOH_AUTH`` names (``shared.bus.zenoh_config``);
- ``router.json`` (a fleet: ``router_<host>.json`` each): a router's ``usrpwd``,
  ``access_control`` (and ``tls``), which ``liftnav router`` loads from the file
  ``LIFTNAV_ZENOH_ROUTER`` names;
- with TLS: ``ca.pem`` and a certificate and key per router and subject.

Every service program is a subject (its username is the program's name) with the rights of its
``Ports`` (``shared.ports``): it may put only on the keys it publishes, declare subscribers
(and be sent puts) only on the keys it subscribes to, declare queryables (and be sent queries)
only on the keys it serves, query only the keys it queries; its own Health and liveliness keys
come with it. The operator (``liftnav mission``, ``liftnav status``, the demos) and the viewer
(``liftnav view``) are subjects of their own. Anything else is denied
(``default_permission: deny``), and a client without credentials is refused at the handshake.
"""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from shared import keys

AUTH_ENV = "LIFTNAV_ZENOH_AUTH"  # a client's credentials file
ROUTER_ENV = "LIFTNAV_ZENOH_ROUTER"  # a router's authentication and access rules
OPERATOR = "operator"
VIEWER = "viewer"


class SecurityError(ValueError):
    """A credentials or router security file that cannot be used; names the file and a fix."""


@dataclass(frozen=True)
class Subject:
    """One client identity and the key expressions of each thing it may do."""

    name: str
    publishes: tuple[str, ...] = ()  # put, delete
    subscribes: tuple[str, ...] = ()  # declare subscribers; be sent puts
    serves: tuple[str, ...] = ()  # declare queryables; be sent queries; reply
    queries: tuple[str, ...] = ()  # query; be sent replies
    tokens: tuple[str, ...] = ()  # declare liveliness tokens
    watches: tuple[str, ...] = ()  # liveliness subscribers and queries


def service_subject(
    name: str,
    service: str,
    robot: str = "",
    building: str = "",
    sim_time: bool = False,
    every_robot: bool = False,
) -> Subject:
    """The subject of one service program, from its spec's ports (robot and building as the
    deployment passes them: a building-wide service has no robot); ``every_robot``: its
    ports for any robot (``*``), its own keys under its instance."""
    from shared.ports import resolve
    from shared.service import load_object

    spec = load_object(f"services.{service}.spec:SPEC")
    robot = robot if spec.per_robot else ""
    instance = robot or building or spec.name
    ports = resolve(spec.ports, spec.name, instance, "" if every_robot else robot, building)
    echoes = tuple(
        k
        for s in ports.serves
        if "*" not in s
        for k in (keys.served_request(s), keys.served_reply(s))
    )
    health, alive = [keys.health(spec.name, instance)], [keys.alive(spec.name, instance)]
    if every_robot:  # the fleet simulator reports each robot's devices under that robot
        health.append(keys.health(spec.name, instance).rsplit("/", 1)[0] + "/*")
        alive.append(keys.alive(spec.name, instance).rsplit("/", 1)[0] + "/*")
    return Subject(
        name=name,
        publishes=(*ports.publishes, *health, *echoes),
        subscribes=(*ports.subscribes, *((keys.sim_clock(),) if sim_time else ())),
        serves=ports.serves,
        queries=ports.queries,
        tokens=tuple(alive),
    )


def operator_subject(sim: bool = False) -> Subject:
    """What the operator's commands need: send and cancel missions and follow them
    (``liftnav mission``, ``liftnav demo``), see every service's Health and liveliness
    (``liftnav status``) and the cars' claims; in a simulation also read the simulator's truth
    and clock and unplug emulated devices (the demos' reports and faults)."""
    watch = (keys.health_all(), "liftnav/*/task/status", "liftnav/*/nav/pose")
    watch += ("liftnav/building/*/elevator/*/claim",)  # which robot holds which car
    if sim:  # the demos' reports: the simulator's truth and clock
        watch += ("liftnav/sim/truth/**", keys.sim_clock())
    return Subject(
        name=OPERATOR,
        publishes=("liftnav/sim/device/*",) if sim else (),
        subscribes=watch,
        queries=("liftnav/*/task/goal", "liftnav/*/task/cancel"),
        watches=(keys.alive_all(),),
    )


def viewer_subject() -> Subject:
    """``liftnav view`` (Foxglove): reads everything, asks for the robots' latched maps, and
    sends the goals a Foxglove user gives (a mission, as the operator may); puts nothing."""
    return Subject(
        name=VIEWER,
        subscribes=(keys.all_keys(),),
        queries=("liftnav/*/map", "liftnav/*/task/goal"),
    )


# (flow, messages) per right: what the router lets in from the subject, and what it sends it
_RIGHTS = {
    "publishes": (("ingress", ("put", "delete")),),
    "subscribes": (("ingress", ("declare_subscriber",)), ("egress", ("put", "delete"))),
    "serves": (
        ("ingress", ("declare_queryable", "reply")),
        ("egress", ("query",)),
    ),
    "queries": (("ingress", ("query",)), ("egress", ("reply",))),
    "tokens": (("ingress", ("liveliness_token",)),),
    "watches": (
        ("ingress", ("declare_liveliness_subscriber", "liveliness_query")),
        ("egress", ("liveliness_token", "reply")),
    ),
}


def access_control(subjects: list[Subject], router_links: tuple[str, ...] = ()) -> dict:
    """zenoh's ``access_control`` config: default deny, each subject's rights as rules.
    ``router_links``: usernames of other routers linked to this one (a fleet's), allowed
    everything under ``liftnav/**`` (each router guards its own clients)."""
    rules, policies, subj = [], [], []
    for s in subjects:
        ids = []
        for right, flows in _RIGHTS.items():
            exprs = sorted(set(getattr(s, right)))
            if not exprs:
                continue
            for flow, messages in flows:
                rid = f"{s.name}:{right}:{flow}"
                rules.append(
                    {
                        "id": rid,
                        "permission": "allow",
                        "flows": [flow],
                        "messages": list(messages),
                        "key_exprs": exprs,
                    }
                )
                ids.append(rid)
        # every client hears of the others' subscribers and queryables, however wide their key
        # expressions (the recorder's liftnav/**): a publisher that does not sends nothing after
        # its first message; a declaration carries no data
        rid = f"{s.name}:declarations:egress"
        rules.append(
            {
                "id": rid,
                "permission": "allow",
                "flows": ["egress"],
                "messages": ["declare_subscriber", "declare_queryable"],
                "key_exprs": [keys.all_keys()],
            }
        )
        ids.append(rid)
        subj.append({"id": s.name, "usernames": [s.name]})
        policies.append({"id": s.name, "rules": ids, "subjects": [s.name]})
    if router_links:
        rules.append(
            {
                "id": "router-links",
                "permission": "allow",
                "flows": ["ingress", "egress"],
                "messages": sorted({m for fl in _RIGHTS.values() for _, ms in fl for m in ms}),
                "key_exprs": [keys.all_keys()],
            }
        )
        # the router that opens a link shows its username; the one that accepts it only its
        # certificate (user-password authentication goes one way)
        subj.append({"id": "router-links", "usernames": list(router_links)})
        subj.append({"id": "router-links-tls", "cert_common_names": list(router_links)})
        policies.append(
            {
                "id": "router-links",
                "rules": ["router-links"],
                "subjects": ["router-links", "router-links-tls"],
            }
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subj,
        "policies": policies,
    }


def write_private(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` readable by its owner only (created 0600, never wider)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(path, 0o600)


def write_security(
    folder: Path,
    subjects: list[Subject],
    tls_names: tuple[str, ...] | None = None,
    routers: dict[str, tuple[str, ...]] | None = None,
) -> dict[str, Path]:
    """Credentials for every subject and each router's file, in ``folder`` (0700); a fresh
    random password each time. ``routers``: router name -> the host names and addresses it is
    reached at (default one, ``router``); several routers (a fleet's) link to each other as
    users of the same dictionary, under the same rules. ``tls_names`` given (the single
    router's names), or several routers: also a CA and certificates for mutual TLS links
    (``shared.security_tls``). Returns the file of each subject and router by its name."""
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    routers = routers or {"router": tls_names or ()}
    linked = tuple(routers) if len(routers) > 1 else ()
    tls: dict[str, dict] = {}
    if tls_names is not None or linked:
        from shared.security_tls import write_tls

        tls = write_tls(folder, [s.name for s in subjects], routers)
    users = [s.name for s in subjects] + list(linked)
    passwords = {u: secrets.token_urlsafe(24) for u in users}
    write_private(folder / "users.txt", "".join(f"{u}:{p}\n" for u, p in passwords.items()))
    out = {}
    for s in subjects:
        out[s.name] = folder / f"{s.name}.json"
        cred = {"user": s.name, "password": passwords[s.name]}
        if s.name in tls:
            cred["tls"] = tls[s.name]
        write_private(out[s.name], json.dumps(cred))
    rules = access_control(subjects, router_links=linked)
    for name in routers:
        router = {
            "usrpwd": {
                "user": name,
                "password": passwords.get(name, secrets.token_urlsafe(24)),
                "dictionary_file": str(folder / "users.txt"),
            },
            "access_control": rules,
            **({"tls": tls[name]} if name in tls else {}),
        }
        out[name] = folder / f"{name}.json"
        write_private(out[name], json.dumps(router, indent=1))
    return out


def _read(path: str, what: str) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SecurityError(
            f"{what} {path}: cannot be read ({exc}); run `liftnav up` again to write it"
        ) from None
    if not isinstance(data, dict):
        raise SecurityError(f"{what} {path}: not a JSON object; run `liftnav up` again")
    return data


def client_security(path: str | None = None) -> dict | None:
    """A client's ``usrpwd`` (and ``tls``, for TLS links) from ``path``, else the file
    ``AUTH_ENV`` names; None when neither (an open bus)."""
    path = path or os.environ.get(AUTH_ENV)
    if not path:
        return None
    data = _read(path, "credentials file")
    if not isinstance(data.get("user"), str) or not isinstance(data.get("password"), str):
        raise SecurityError(f"credentials file {path}: needs string fields user and password")
    out = {"usrpwd": {"user": data["user"], "password": data["password"]}}
    if isinstance(data.get("tls"), dict):
        out["tls"] = data["tls"]
    return out


def router_security(path: str | None = None) -> dict | None:
    """A router's authentication and access rules (``router.json``): from ``path``, else the
    file ``ROUTER_ENV`` names; None when neither."""
    path = path or os.environ.get(ROUTER_ENV)
    if not path:
        return None
    data = _read(path, "router security file")
    for k in ("usrpwd", "access_control"):
        if not isinstance(data.get(k), dict):
            raise SecurityError(f"router security file {path}: no {k!r} object")
    return data


# -- deployments ----------------------------------------------------------------------------------
def secure_programs(programs: list, run_dir: Path) -> list:
    """The programs with their credentials: each service its own file (``AUTH_ENV``), the
    router its authentication and rules (``ROUTER_ENV``). Other commands get none (they do
    not use the bus, or are refused)."""
    from dataclasses import replace

    folder = run_dir / "security"
    out = []
    for p in programs:
        env = {}
        if p.service:
            env[AUTH_ENV] = str(folder / f"{p.name}.json")
        elif (p.process or p.name) == "router":
            env[ROUTER_ENV] = str(folder / f"{router_name(p.host)}.json")
        out.append(replace(p, environment={**p.environment, **env}))
    return out


def router_name(host: str = "") -> str:
    """The router's name (its file, certificate and link username): one per fleet host."""
    return f"router_{host}" if host else "router"


def deployment_subjects(d) -> list[Subject]:
    """Every service program of deployment ``d`` as a subject, and the operator. A fleet's
    building host serves every robot (the simulator of all of them): its rights cover any
    robot's keys."""
    from shared.building import load_building

    building = load_building(d.root / d.building).name if d.building else ""
    subjects = [
        service_subject(
            p.name, p.service, p.robot, building, d.use_sim_time, every_robot=p.host == "building"
        )
        for p in d.programs
        if p.service
    ]
    return [*subjects, operator_subject(sim=d.use_sim_time), viewer_subject()]


def deployment_routers(d) -> dict[str, tuple[str, ...]]:
    """Each router of ``d`` and the addresses it is reached at: its own, and for a fleet's
    building router also every robot host's end of its link (the relay standing for the
    network on one machine)."""
    out: dict[str, tuple[str, ...]] = {}
    links = [a for p in d.programs for a in _connects(p.command)]
    for p in d.programs:
        if (p.process or p.name) == "router":
            own = tuple(endpoint_host(e) for e in flag_values(p.command, "--endpoint"))
            out[router_name(p.host)] = own + (tuple(links) if p.host == "building" else ())
    return out


def flag_values(command: str, flag: str) -> list[str]:
    """The values a program's command line gives ``flag`` (``--endpoint X``)."""
    import shlex

    words = shlex.split(command)
    return [words[i + 1] for i, w in enumerate(words[:-1]) if w == flag]


def endpoint_host(endpoint: str) -> str:
    """``tcp/127.0.0.2:7450`` -> ``127.0.0.2``."""
    return endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")


def _connects(command: str) -> list[str]:
    return [endpoint_host(e) for e in flag_values(command, "--connect")]


def operator_auth(d) -> str | None:
    """The operator's credentials file of a secured deployment (None when it is open)."""
    return str(d.run_dir / "security" / f"{OPERATOR}.json") if d.security else None
