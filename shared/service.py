"""How every service starts: a ``ServiceSpec`` handed to ``run_service``.

    # services/nav/spec.py: cheap to import (names, key functions, dotted paths)
    SPEC = ServiceSpec(name="nav", summary="AMCL, costmaps, Dijkstra, TEB",
                       config="services.nav.config:NavConfig", build="services.nav.node:build",
                       ports=Ports(subscribes=(keys.scan, ...), publishes=(keys.cmd_vel, ...)),
                       building="optional", period_s=lambda cfg: 1 / cfg.controller.control_rate_hz)
    # services/nav/__main__.py
    sys.exit(run_service(SPEC))

The runner owns what every service shares: the flags (``--config --robot --endpoint --building
--use-sim-time --set -v`` and the spec's own), logging, SIGINT/SIGTERM, the config (one loader,
``shared.config``), the building, the bus (a context manager), the clock, and the lifecycle of
Nav2's lifecycle nodes: *configure* (``build(ctx)`` wires the service), *activate*
(``service.activate()``: liveliness, latched-state queries, threads), the tick loop, *close*.
Bad flags, config, building or endpoint exit with status 2 and one line (supervisord does not
restart those); ``guard.TickGuard`` keeps a failing tick from ending the service, and after
``max_failed_ticks`` failures in a row exits 1 so that supervisord restarts it.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import yaml

from shared.ports import Ports, ResolvedPorts, resolve

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # shared.bus.DEFAULT_ENDPOINT, without importing zenoh


@dataclass(frozen=True)
class Flag:
    """A service's own flag: ``field`` is the dotted config field it sets (``--initial-floor``
    -> ``initial_floor``); ``to_fields`` maps the value to several fields; with neither it is
    only kept in ``ctx.args`` for ``build``."""

    name: str
    help: str
    field: str = ""
    to_fields: Callable[[Any], dict[str, Any]] | None = None
    kind: Literal["str", "int", "float", "switch"] = "str"
    default: Any = None


def robots_field(value: str) -> dict[str, Any]:
    """``--robots r1,r2``: the deployment's robots as the config's ``robots`` (a service that
    serves or hears from robots ignores the others, and counts them)."""
    from shared.keys import validate_id

    robots = [r.strip() for r in str(value).split(",") if r.strip()]
    for r in robots:
        validate_id("robot", r)
    return {"robots": robots}


ROBOTS_FLAG_HELP = "the deployment's robots, comma-separated: others are ignored and counted"


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    summary: str
    config: str  # "module:Class" of the config dataclass
    build: str  # "module:function", build(ctx) -> Service
    ports: Ports = Ports()
    building: Literal["required", "optional", "none"] = "none"
    per_robot: bool = True  # False: one for the building; its instance id is the building's name
    flags: tuple[Flag, ...] = ()
    period_s: float | Callable[[Any], float] = 0.1  # tick period, or a function of the config
    max_failed_ticks: int = 50  # ticks failing in a row before the service exits for a restart
    tick_clock: Literal["service", "wall"] = (
        "service"  # "wall": the simulator, which makes sim time
    )

    def tick_period_s(self, cfg: Any) -> float:
        return float(self.period_s(cfg) if callable(self.period_s) else self.period_s)


class Service(Protocol):
    """What ``build`` returns. ``node`` is its ``shared.node.Node`` (Health, counters)."""

    node: Any

    def activate(self) -> None: ...

    def tick(self) -> None: ...

    def close(self) -> None: ...


@dataclass
class ServiceContext:
    spec: ServiceSpec
    args: argparse.Namespace
    config: Any
    bus: Any
    clock: Any
    building: Any  # shared.building.Building | None
    stop: threading.Event
    robot: str
    instance: str
    ports: ResolvedPorts = field(default_factory=ResolvedPorts)


def load_object(path: str) -> Any:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


# -- flags ---------------------------------------------------------------------------------------
def parser_for(spec: ServiceSpec) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"python -m services.{spec.name}", description=spec.summary)
    p.add_argument(
        "--config",
        help=f"params YAML, e.g. deploy/params/{spec.name}.yaml (default: built-in defaults)",
    )
    if spec.per_robot:
        p.add_argument("--robot", default="r1", help="robot id in key expressions (default r1)")
    p.add_argument(
        "--endpoint",
        default=DEFAULT_ENDPOINT,
        help=f"zenoh router endpoint (default {DEFAULT_ENDPOINT})",
    )
    if spec.building != "none":
        p.add_argument(
            "--building",
            required=spec.building == "required",
            help="building.yaml" + (" (optional)" if spec.building == "optional" else ""),
        )
    p.add_argument(
        "--use-sim-time",
        action="store_true",
        help="follow liftnav/sim/clock instead of the wall clock",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a config field (dotted for sections, value in YAML), repeatable",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    for f in spec.flags:
        if f.kind == "switch":
            p.add_argument(f.name, action="store_true", help=f.help)
        else:
            p.add_argument(
                f.name,
                type={"str": str, "int": int, "float": float}[f.kind],
                default=f.default,
                help=f.help,
            )
    return p


def config_overrides(spec: ServiceSpec, args: argparse.Namespace) -> dict[str, Any]:
    """Dotted config fields set by the spec's flags and by ``--set``."""
    out: dict[str, Any] = {}
    for f in spec.flags:
        value = getattr(args, f.name.lstrip("-").replace("-", "_"))
        if value is None or value is False:
            continue
        if f.to_fields is not None:
            out.update(f.to_fields(value))
        elif f.field:
            out[f.field] = value
    for item in args.set:
        name, eq, text = item.partition("=")
        if not eq or not name:
            raise ValueError(
                f"--set {item!r}: write FIELD=VALUE, e.g. --set controller.control_rate_hz=20"
            )
        try:
            out[name.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"--set {item!r}: the value is not YAML") from None
    return out


# -- the runner ----------------------------------------------------------------------------------
def run_service(
    spec: ServiceSpec,
    argv: list[str] | None = None,
    connect: Callable[[str, str, threading.Event], Any] | None = None,
    stop: threading.Event | None = None,
) -> int:
    """Parse flags, configure, activate, tick until SIGINT/SIGTERM (or ``stop``), close; the exit
    status. ``connect(endpoint, name, stop) -> bus`` replaces the zenoh client (tests)."""
    args = parser_for(spec).parse_args(argv)
    robot = getattr(args, "robot", "")
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        stream=sys.stderr,
        format=f"%(asctime)s {spec.name}{f'[{robot}]' if robot else ''} %(levelname)s %(message)s",
    )
    log = logging.getLogger(f"liftnav.{spec.name}")
    try:
        cfg, building = _configure(spec, args)
    except (ValueError, OSError) as exc:
        print(f"{spec.name}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    from shared.clock import SimClock, WallClock

    try:
        bus = (connect or _zenoh)(args.endpoint, spec.name, stop)
    except RuntimeError as exc:  # BusError: stopped while waiting for the router
        print(f"{spec.name}: {exc}", file=sys.stderr)
        return 1
    with bus:
        clock = SimClock(bus) if args.use_sim_time else WallClock()
        ctx = make_context(spec, args, cfg, building, bus, clock, stop)
        try:
            service = load_object(spec.build)(ctx)
        except (ValueError, OSError) as exc:
            print(f"{spec.name}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
            return 2
        try:
            service.activate()
            log.info(
                "%s up (%s, router %s%s)",
                spec.name,
                ctx.instance,
                args.endpoint,
                ", sim time" if args.use_sim_time else "",
            )
            from shared.guard import run_guarded

            pace = (
                clock if spec.tick_clock == "service" else None
            )  # the period in the service's seconds
            rc = run_guarded(
                service, bus, spec.tick_period_s(cfg), stop, spec.max_failed_ticks, log, pace
            )
        finally:
            service.close()
    log.info("%s stopped", spec.name)
    return rc


def configure(spec: ServiceSpec, argv: list[str]) -> tuple[argparse.Namespace, Any, Any]:
    """The flags, config and building ``run_service`` would start ``spec`` with (ValueError or
    OSError naming what is wrong; argparse exits on an unknown flag). ``liftnav log rerun --step``
    builds a service from these in its own process."""
    args = parser_for(spec).parse_args(argv)
    cfg, building = _configure(spec, args)
    return args, cfg, building


def make_context(
    spec: ServiceSpec,
    args: argparse.Namespace,
    cfg: Any,
    building: Any,
    bus: Any,
    clock: Any,
    stop: threading.Event,
) -> ServiceContext:
    robot = getattr(args, "robot", "") or ""
    bname = building.name if building is not None else ""
    instance = robot or bname or spec.name
    ports = resolve(spec.ports, spec.name, instance, robot, bname)
    return ServiceContext(spec, args, cfg, bus, clock, building, stop, robot, instance, ports)


def _zenoh(endpoint: str, name: str, stop: threading.Event) -> Any:
    from shared.bus import ZenohBus

    return ZenohBus.connect(endpoint, name=name, stop=stop)


def _configure(spec: ServiceSpec, args: argparse.Namespace) -> tuple[Any, Any]:
    """The config and the building, or ValueError naming what is wrong."""
    from shared.building import load_building
    from shared.bus import check_endpoint
    from shared.config import load_config
    from shared.keys import validate_id

    if getattr(args, "robot", None) is not None:
        validate_id("robot", args.robot)
    check_endpoint(args.endpoint)
    cfg = load_config(
        load_object(spec.config), args.config, config_overrides(spec, args), spec.name
    )
    path = getattr(args, "building", None)
    return cfg, (load_building(path) if path else None)
