"""What a service reads and writes, declared once with the key functions of ``shared.keys``.

    Ports(subscribes=(keys.scan, keys.odom), publishes=(keys.cmd_vel,), serves=(keys.nav_goal,),
          queries=(keys.robot_map, keys.building_transforms))

A key function's parameters say what it needs: ``robot`` is the service's robot, ``building``
its building's name; a function with no parameters is a fixed key or a wildcard over every
robot. ``resolve`` turns the declaration into key expressions; ``Node`` refuses to wire or
publish a key outside them (``UndeclaredKey``), so the declaration cannot drift from the code.
Health and liveliness keys are every service's own and need no declaration.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

from shared import keys
from shared.keyexpr import key_matches

KeyFn = Callable[..., str]
KINDS = ("subscribes", "publishes", "serves", "queries")


class UndeclaredKey(RuntimeError):
    """A node used a key that its service's ``Ports`` do not declare: a bug, fix the declaration."""


@dataclass(frozen=True)
class Ports:
    subscribes: tuple[KeyFn, ...] = ()
    publishes: tuple[KeyFn, ...] = ()
    serves: tuple[KeyFn, ...] = ()
    queries: tuple[KeyFn, ...] = ()


@dataclass(frozen=True)
class ResolvedPorts:
    """The declaration as key expressions, for one robot and building."""

    subscribes: tuple[str, ...] = ()
    publishes: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()
    queries: tuple[str, ...] = ()
    own: tuple[str, ...] = field(default=())  # health and liveliness of the service itself

    def allows(self, kind: str, key_expr: str) -> bool:
        return any(key_matches(p, key_expr) for p in (*getattr(self, kind), *self.own))

    def check(self, kind: str, key_expr: str, service: str) -> None:
        if not self.allows(kind, key_expr):
            declared = ", ".join(getattr(self, kind)) or "nothing"
            raise UndeclaredKey(
                f"{service} {kind} {key_expr!r}, which its spec does not declare "
                f"(declared: {declared}); add the key function to its Ports"
            )


def resolve_key(fn: KeyFn, robot: str = "", building: str = "") -> str:
    """``fn`` called with the ids its parameters name; without a robot or a building that part
    is ``*``."""
    params = inspect.signature(fn).parameters
    args = []
    for name in params:
        if name == "robot":
            args.append(robot or _ANY)
        elif name == "building":
            args.append(building or _ANY)
        else:
            raise ValueError(
                f"key function {fn.__name__}({name}) cannot be declared: "
                f"declare its wildcard form (e.g. building_maps for building_map)"
            )
    return fn(*args).replace(_ANY, "*")


_ANY = "ANY-ROBOT"  # a valid id that stands for the wildcard while the key function runs


def resolve(
    ports: Ports, service: str, instance: str, robot: str = "", building: str = ""
) -> ResolvedPorts:
    def each(fns: tuple[KeyFn, ...]) -> tuple[str, ...]:
        return tuple(resolve_key(f, robot, building) for f in fns)

    own = (keys.health(service, instance), keys.alive(service, instance))
    return ResolvedPorts(
        each(ports.subscribes), each(ports.publishes), each(ports.serves), each(ports.queries), own
    )
