"""Bad payloads for every key a service reads: the fuzz of the node boundary (issue 16).

``INPUTS`` lists what each service subscribes to or serves, with the message type it expects;
``inputs(robot, building, elevators)`` turns it into concrete ``Target`` keys. ``BadPayloads``
draws payloads of five kinds for a target's type:

- ``random_bytes``: noise, half of it starting like a msgpack map;
- ``mutated``: a valid sample message with bytes overwritten, cut off or duplicated;
- ``bad_values``: a well-formed message of the type with one field set to a value a consumer
  cannot use (NaN, inf, 0, negative, an empty id, an array of the wrong ndim, dtype or length);
- ``bomb``: a zlib array that inflates far past the shape it declares, one that declares a
  shape over the type's limit, or (types without arrays) a payload over the type's size limit;
- ``wrong_type``: a valid message of another type.

Some ``mutated`` and ``bad_values`` payloads still decode into a message the rules accept (a
flipped bit in a float, an empty free-text field): the fuzz then checks that the service copes
with an odd but legal value. Everything is drawn from the ``numpy.random.Generator`` passed in::

    gen = BadPayloads(np.random.default_rng(16))
    for case in gen.cases(inputs("r1", "gdc", ["east"]), 10_000):
        bus.publish(case.target.key, case.payload)     # or bus.query(...) when case.target.query
"""

from __future__ import annotations

import math
import typing
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache

import msgspec
import numpy as np

from shared import keys
from shared.codec import encode
from shared.msgs import (
    ALL_MESSAGE_TYPES,
    Clock,
    DoorState,
    ElevatorCall,
    ElevatorClaim,
    FloorState,
    HelpRequest,
    LaserScan,
    Message,
    NavGoal,
    NavStatus,
    OccupancyGrid,
    Odometry,
    PeopleTracks,
    PoseEstimate,
    Pressure,
    RGBDFrame,
    TaskCancel,
    TaskGoal,
    TaskStatus,
    Twist,
)
from shared.sample_traffic import sample_message

KINDS = ("random_bytes", "mutated", "bad_values", "bomb", "wrong_type")
BOMB_INFLATED_BYTES = 64 << 20  # what a bomb inflates to without the codec's cap

# service -> (key function, expected type, served as a queryable); ``inputs`` fills in the ids.
# The key functions are those the services' node.py files subscribe and serve.
INPUTS: dict[str, list[tuple[Callable[..., str], type[Message], bool]]] = {
    "hw_bridge": [
        (keys.cmd_vel, Twist, False),
        (keys.hri_request, HelpRequest, False),
        (keys.elevator_call, ElevatorCall, False),
    ],
    "elevator_monitor": [
        (keys.scan, LaserScan, False),
        (keys.pressure, Pressure, False),
        (keys.nav_pose, PoseEstimate, False),
        (keys.task_status, TaskStatus, False),
    ],
    "map_mux": [(keys.elevator_floor, FloorState, False)],
    "people_tracker": [
        (keys.scan, LaserScan, False),
        (keys.rgbd, RGBDFrame, False),
        (keys.nav_pose, PoseEstimate, False),
        (keys.elevator_door, DoorState, False),
        (keys.robot_map, OccupancyGrid, False),
    ],
    "nav": [
        (keys.scan, LaserScan, False),
        (keys.robot_map, OccupancyGrid, False),
        (keys.odom, Odometry, False),
        (keys.elevator_door, DoorState, False),
        (keys.people, PeopleTracks, False),
        (keys.nav_initial_pose, PoseEstimate, False),
        (keys.nav_goal, NavGoal, True),
    ],
    "task_planner": [
        (keys.nav_pose, PoseEstimate, False),
        (keys.nav_status, NavStatus, False),
        (keys.elevator_door, DoorState, False),
        (keys.elevator_floor, FloorState, False),
        (keys.people, PeopleTracks, False),
        (keys.elevator_claim, ElevatorClaim, False),
        (keys.task_goal, TaskGoal, True),
        (keys.task_cancel, TaskCancel, True),
    ],
    "any_sim_time": [(keys.sim_clock, Clock, False)],
}


@dataclass(frozen=True)
class Target:
    key: str
    typ: type[Message]
    query: bool = False  # a queryable: send the payload as a query, not a publication


@dataclass(frozen=True)
class Case:
    target: Target
    kind: str
    payload: bytes


def inputs(
    robot: str, building: str, elevators: list[str], services: list[str] | None = None
) -> list[Target]:
    """The concrete keys ``services`` (default: all) read, one Target per (key, type)."""
    out: dict[tuple[str, type, bool], Target] = {}
    for svc in services or list(INPUTS):
        for fn, typ, query in INPUTS[svc]:
            for key in _fill(fn, robot, building, elevators):
                out.setdefault((key, typ, query), Target(key, typ, query))
    return list(out.values())


def _fill(fn: Callable[..., str], robot: str, building: str, elevators: list[str]) -> list[str]:
    if fn in (keys.elevator_call, keys.elevator_claim):
        return [fn(building, e) for e in elevators]
    if fn is keys.sim_clock:
        return [fn()]
    return [fn(robot)]


class BadPayloads:
    """Draws bad payloads; see the module docstring for the kinds."""

    def __init__(self, rng: np.random.Generator, bomb_bytes: int = BOMB_INFLATED_BYTES) -> None:
        self.rng = rng
        self.bomb_bytes = bomb_bytes
        self._valid: dict[type, list[bytes]] = {}
        self._oversized: dict[type, bytes] = {}

    def cases(
        self, targets: list[Target], n: int, kinds: tuple[str, ...] = KINDS
    ) -> Iterator[Case]:
        """``n`` cases, round-robin over the targets, each of a kind drawn from ``kinds``."""
        for i in range(n):
            t = targets[i % len(targets)]
            kind = kinds[int(self.rng.integers(len(kinds)))]
            yield Case(t, kind, self.payload(t.typ, kind))

    def payload(self, typ: type[Message], kind: str) -> bytes:
        draw = {
            "random_bytes": self.random_bytes,
            "mutated": self.mutated,
            "bad_values": self.bad_values,
            "bomb": self.bomb,
            "wrong_type": self.wrong_type,
        }[kind]
        return draw(typ)

    # -- the kinds --------------------------------------------------------------------------------
    def random_bytes(self, typ: type[Message]) -> bytes:
        n = int(self.rng.integers(0, 2048))
        head = bytes([0x80 | int(self.rng.integers(16))]) if self.rng.random() < 0.5 else b""
        return head + self.rng.bytes(n)

    def mutated(self, typ: type[Message]) -> bytes:
        buf = bytearray(self.valid(typ))
        op = int(self.rng.integers(3))
        if op == 0:  # overwrite a few bytes
            for _ in range(int(self.rng.integers(1, 9))):
                buf[int(self.rng.integers(len(buf)))] = int(self.rng.integers(256))
        elif op == 1:  # cut off
            del buf[int(self.rng.integers(len(buf))) :]
        else:  # a slice repeated in place
            a = int(self.rng.integers(len(buf)))
            b = min(len(buf), a + int(self.rng.integers(1, 64)))
            buf[a:a] = buf[a:b]
        return bytes(buf)

    def bad_values(self, typ: type[Message]) -> bytes:
        msg = sample_message(typ, self.rng, int(self.rng.integers(1000)), stamp_ns=self._stamp())
        spots = _value_spots(typ)
        path, kind = spots[int(self.rng.integers(len(spots)))]
        current = _get(msg, path)
        bad = _bad_value(kind, current, self.rng)
        return encode(_replace(msg, path, bad))

    def bomb(self, typ: type[Message]) -> bytes:
        arrays = [p for p, k in _value_spots(typ) if k == "array" and "." not in p]
        if not arrays:  # no array to inflate: a payload over the type's size limit instead
            return self._oversize(typ)
        raw = msgspec.msgpack.decode(self.valid(typ))
        field = arrays[int(self.rng.integers(len(arrays)))]
        if self.rng.random() < 0.75:  # declares a few bytes, inflates to bomb_bytes
            raw[field] = {
                "dtype": "|u1",
                "shape": [16],
                "data": zlib_zeros(self.bomb_bytes),
                "codec": "zlib",
            }
        else:  # declares more than the type may carry
            side = int(math.isqrt(typ.MAX_BYTES)) + 1
            raw[field] = {
                "dtype": "|u1",
                "shape": [side, side],
                "data": zlib_zeros(side * side),
                "codec": "zlib",
            }
        return msgspec.msgpack.encode(raw)

    def wrong_type(self, typ: type[Message]) -> bytes:
        others = [t for t in ALL_MESSAGE_TYPES if t is not typ]
        return self.valid(others[int(self.rng.integers(len(others)))])

    # -- helpers ----------------------------------------------------------------------------------
    def valid(self, typ: type[Message]) -> bytes:
        """One of a few valid sample payloads of ``typ`` (built once)."""
        pool = self._valid.get(typ)
        if pool is None:
            pool = self._valid[typ] = [
                encode(sample_message(typ, self.rng, i, stamp_ns=self._stamp())) for i in range(4)
            ]
        return pool[int(self.rng.integers(len(pool)))]

    def _stamp(self) -> int:
        return int(self.rng.integers(1, 1 << 62))

    def _oversize(self, typ: type[Message]) -> bytes:
        """A valid message of ``typ`` padded (with a field no decoder knows) past its size limit."""
        if typ not in self._oversized:
            raw = msgspec.msgpack.decode(self.valid(typ))
            raw["padding"] = b"\0" * (typ.MAX_BYTES + 1)
            self._oversized[typ] = msgspec.msgpack.encode(raw)
        return self._oversized[typ]


@cache
def zlib_zeros(n: int) -> bytes:
    """``n`` zero bytes as a zlib stream (about n / 1000 bytes), built in milliseconds without
    holding n bytes: after a full flush deflate output depends only on the block, so one
    compressed 1 MiB block is repeated, then the final empty block and the Adler-32 of n zeros."""
    block = 1 << 20
    full, rest = divmod(n, block)
    c = zlib.compressobj(9)
    parts = [c.compress(bytes(block)) + c.flush(zlib.Z_FULL_FLUSH)] if full else []
    if full > 1:
        parts.append((c.compress(bytes(block)) + c.flush(zlib.Z_FULL_FLUSH)) * (full - 1))
    parts.append(c.compress(bytes(rest)) + c.flush(zlib.Z_FULL_FLUSH))
    adler = ((n % 65521) << 16) | 1  # Adler-32 of zeros: A = 1, B = n (mod 65521)
    return b"".join(parts) + b"\x03\x00" + adler.to_bytes(4, "big")


# -- bad values ----------------------------------------------------------------------------------
@cache
def _value_spots(cls: type) -> list[tuple[str, str]]:
    """(dotted field, kind) of every field a bad value can go into; kinds: float, int, str,
    array, floats."""
    hints = typing.get_type_hints(cls)
    out: list[tuple[str, str]] = []
    for name in cls.__struct_fields__:
        tp = hints[name]
        if name == "header":
            continue
        if tp is float or tp is int or tp is str:
            out.append((name, tp.__name__))
        elif tp is np.ndarray:
            out.append((name, "array"))
        elif tp == list[float]:
            out.append((name, "floats"))
        elif isinstance(tp, type) and issubclass(tp, msgspec.Struct):
            out.extend((f"{name}.{p}", k) for p, k in _value_spots(tp))
    return out or [("header.stamp_ns", "int")]


def _bad_value(kind: str, current: object, rng: np.random.Generator) -> object:
    pick = lambda options: options[int(rng.integers(len(options)))]  # noqa: E731
    if kind == "float":
        return pick([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e300, -1e300])
    if kind == "int":
        return pick([0, -1, 2**63 - 1, -(2**63)])
    if kind == "str":
        return pick(["", "x" * 5000, "../..", "\0"])
    if kind == "floats":
        return pick([[], [math.nan] * 9, [1.0] * 3, [math.inf] * 16])
    a = current if isinstance(current, np.ndarray) else np.zeros(0)
    return pick(
        [
            a.reshape(1, -1) if a.size else np.zeros((2, 2), a.dtype),  # one more dimension
            a.ravel()[:1],  # too short, and one dimension fewer
            a.astype(np.float64)
            if a.dtype.kind != "f"
            else np.zeros(a.shape, np.int8),  # another dtype
            np.full(a.shape, np.nan, np.float32) if a.ndim else np.array([np.nan], np.float32),
            np.zeros((0,) * max(a.ndim, 1), a.dtype),  # empty
        ]
    )


def _get(msg: object, path: str) -> object:
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def _replace(msg: msgspec.Struct, path: str, value: object) -> msgspec.Struct:
    head, _, rest = path.partition(".")
    if not rest:
        return msgspec.structs.replace(msg, **{head: value})
    return msgspec.structs.replace(msg, **{head: _replace(getattr(msg, head), rest, value)})
