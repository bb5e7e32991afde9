"""``liftnav security check DEPLOYMENT``: every host, listener, link, subject and rule of a
deployment, and what is left open: a listener without authentication, a listener beyond
loopback or a link between hosts in plain TCP (readable on the wire), a service without
credentials."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field

from shared.security import AUTH_ENV, ROUTER_ENV, deployment_subjects, endpoint_host, flag_values


@dataclass
class HostReport:
    name: str
    listeners: list[str] = field(default_factory=list)
    links: list[str] = field(default_factory=list)
    services: dict[str, bool] = field(default_factory=dict)  # program -> has credentials
    secured_router: bool = False


def _loopback(endpoint: str) -> bool:
    host = endpoint_host(endpoint)
    return host.startswith("127.") or host in ("localhost", "::1")


def hosts_of(d) -> list[HostReport]:
    """What each host of deployment ``d`` runs, listens on and links to."""
    hosts: dict[str, HostReport] = {}
    for p in d.programs:
        h = hosts.setdefault(p.host or "local", HostReport(p.host or "local"))
        if (p.process or p.name) == "router":
            h.listeners += flag_values(p.command, "--endpoint") or [d.endpoint]
            h.links += flag_values(p.command, "--connect")
            h.secured_router = ROUTER_ENV in p.environment
        elif p.service:
            h.services[p.name] = AUTH_ENV in p.environment
    return list(hosts.values())


def findings(d) -> list[str]:
    """Everything left open, one line each (none: nothing found)."""
    out = []
    for h in hosts_of(d):
        for ep in h.listeners:
            if not h.secured_router:
                out.append(f"host {h.name}: router on {ep} lets any client in (no authentication)")
            if not _loopback(ep) and not ep.startswith("tls/"):
                out.append(f"host {h.name}: listener {ep} beyond loopback without TLS")
        for ep in h.links:
            if not ep.startswith("tls/"):
                out.append(f"host {h.name}: link to {ep} is plain TCP between hosts")
        for prog, has in h.services.items():
            if not has:
                out.append(f"host {h.name}: service {prog} has no credentials")
    return out


def report(d) -> dict:
    subjects = deployment_subjects(d) if d.security else []
    return {
        "deployment": d.name,
        "security": d.security,
        "hosts": [
            {
                "name": h.name,
                "listeners": h.listeners,
                "links": h.links,
                "services": h.services,
                "router_rules": h.secured_router,
            }
            for h in hosts_of(d)
        ],
        "subjects": {
            s.name: {
                k: list(getattr(s, k))
                for k in ("publishes", "subscribes", "serves", "queries", "tokens", "watches")
                if getattr(s, k)
            }
            for s in subjects
        },
        "open": findings(d),
    }


def print_report(rep: dict) -> None:
    print(f"deployment {rep['deployment']}: security {'on' if rep['security'] else 'off'}")
    for h in rep["hosts"]:
        print(f"host {h['name']}")
        for ep in h["listeners"]:
            print(f"  listens  {ep}{'  (access rules)' if h['router_rules'] else ''}")
        for ep in h["links"]:
            print(f"  links to {ep}")
        for prog, has in h["services"].items():
            print(f"  service  {prog}{'' if has else '  (no credentials)'}")
    for name, rights in rep["subjects"].items():
        print(f"subject {name}")
        for right, exprs in rights.items():
            print(f"  {right:10s} {', '.join(exprs)}")
    print(f"open: {len(rep['open'])}")
    for line in rep["open"]:
        print(f"  - {line}")


def run(args: argparse.Namespace) -> int:
    from shared.cli import CliError
    from shared.deploy import DeployError, load_deployment, resolve

    try:
        d = load_deployment(resolve(args.deployment), secure=True if args.secure else None)
    except DeployError as exc:
        raise CliError(str(exc)) from None
    rep = report(d)
    if args.json:
        print(json.dumps(rep))
    else:
        print_report(rep)
    return 1 if rep["open"] else 0


def register(cli) -> None:
    p = cli.group_command("security", "check", run)
    p.add_argument(
        "deployment",
        nargs="?",
        default="sim",
        help="deployment name under deploy/ or a YAML path (default: sim)",
    )
    p.add_argument(
        "--secure", action="store_true", help="check it as `liftnav up --secure` would start it"
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON line")
