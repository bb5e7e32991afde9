"""The thin-node toolkit every service uses: typed subscribe / publish / serve over a ``Bus``,
decode-error counting (a bad payload is counted and logged once per key per second, never
reaches the core, never crashes the node), callback-error counting (an exception in a callback
is counted per key and logged once, then summarised), Health once a second and a liveliness
token.

A node's ``node.py`` gets its ``Node`` from the runner's context (``ctx.node()``) and wires its
core::

    node = ctx.node()
    node.subscribe(keys.scan(robot), LaserScan, on_scan)
    node.activate()                  # liveliness token
    ...                              # the runner calls node.tick(): Health when due

With ``ports`` (the service's declared keys, ``shared.ports``) every subscribe, publish, serve
and query outside the declaration raises ``UndeclaredKey``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

from shared import keys
from shared.bus import Bus
from shared.clock import Clock, WallClock
from shared.codec import DecodeError, decode
from shared.health import ErrorLog, HealthStats
from shared.msgs import Message
from shared.ports import ResolvedPorts, resolve

log = logging.getLogger("liftnav.node")
M = TypeVar("M", bound=Message)


class Node:
    def __init__(
        self,
        bus: Bus,
        service: str,
        instance: str,
        clock: Clock | None = None,
        robot: str = "",
        ports: ResolvedPorts | None = None,
    ) -> None:
        self.bus = bus
        self.ports = ports
        self.service = service
        self.instance = instance
        self.robot = robot or instance
        self.clock = clock or WallClock()
        self.stats = HealthStats(service, instance)
        self._handles: list[Any] = []
        self._token = None
        self._next_health = 0.0
        self._lock = threading.Lock()
        self._errors: ErrorLog | None = None
        self._checked: set[tuple[str, str]] = set()

    def _declared(self, kind: str, key_expr: str) -> None:
        if self.ports is not None and (kind, key_expr) not in self._checked:
            self.ports.check(kind, key_expr, self.service)
            self._checked.add((kind, key_expr))

    def callback_error(self, key: str, exc: Exception) -> None:
        """Count an exception a callback raised for ``key``; log the first, then summaries."""
        self.stats.callback_errors[key] += 1
        if self._errors is None:
            self._errors = ErrorLog(log)
        self._errors.error(
            f"{self.service}/{self.instance} callback for {key}",
            self.stats.callback_errors[key],
            exc,
        )

    @classmethod
    def for_spec(
        cls, spec: Any, bus: Bus, robot: str = "", clock: Clock | None = None, building: str = ""
    ) -> Node:
        """The Node of a service (``shared.service.ServiceSpec``) with its declared ports: instance
        id the robot, else the building, else the service's name."""
        instance = robot or building or spec.name
        return cls(
            bus,
            spec.name,
            instance,
            clock,
            robot,
            ports=resolve(spec.ports, spec.name, instance, robot, building),
        )

    # -- wiring ------------------------------------------------------------------------------------
    def subscribe(self, key_expr: str, typ: type[M], callback: Callable[[str, M], None]) -> None:
        """Deliver decoded ``typ`` messages to ``callback(key, msg)``; count and drop bad payloads,
        count the callback's exceptions."""
        self._declared("subscribes", key_expr)

        def on_payload(key: str, payload: bytes) -> None:
            try:
                msg = decode(payload, typ, key)
            except DecodeError as exc:
                self.stats.decode_error(key, exc)
                return
            self.stats.msgs_in[key] += 1
            try:
                callback(key, msg)
            except Exception as exc:  # noqa: BLE001 - counted in Health; the service goes on
                self.callback_error(key, exc)

        self._handles.append(self.bus.subscribe(key_expr, on_payload))

    def subscribe_raw(self, key_expr: str, callback: Callable[[str, bytes], None]) -> None:
        """Undecoded payloads to ``callback(key, payload)`` (the recorder keeps them as they
        came)."""
        self._declared("subscribes", key_expr)
        self._handles.append(self.bus.subscribe(key_expr, callback))

    def publish(self, key: str, msg: Message, *, drop_ok: bool = False) -> None:
        self._declared("publishes", key)
        self.bus.publish(key, msg, drop_ok=drop_ok)
        self.stats.msgs_out[key] += 1

    def serve(
        self, key_expr: str, request_type: type[M] | None, handler: Callable[[str, M | None], Any]
    ) -> None:
        """Serve a queryable. A request payload that fails to decode is answered with nothing and
        counted. A command (a decoded request) and its reply are also published on
        ``keys.served_request(key)`` / ``served_reply(key)``, so that logs hold them."""
        self._declared("serves", key_expr)

        def on_query(key: str, payload: bytes | None):
            req = None
            if request_type is not None and payload:
                try:
                    req = decode(payload, request_type, key)
                except DecodeError as exc:
                    self.stats.decode_error(key, exc)
                    return None
            self.stats.msgs_in[key] += 1
            reply = handler(key, req)
            if req is not None:
                self._publish_served(key, payload, reply)
            return reply

        self._handles.append(self.bus.serve(key_expr, on_query))
        # a put on a publisher declared a moment before can be lost: declare these now
        declare = getattr(self.bus, "publish_declare", None)
        if request_type is not None and "*" not in key_expr and callable(declare):
            declare(keys.served_request(key_expr))
            declare(keys.served_reply(key_expr))

    def _publish_served(self, key: str, request: bytes | None, reply: Any) -> None:
        try:
            self.bus.publish(keys.served_request(key), request or b"")
            if isinstance(reply, (bytes, Message)):
                self.bus.publish(keys.served_reply(key), reply)
        except Exception as exc:  # noqa: BLE001 - the reply still goes out; the loss is counted
            self.stats.dropped[keys.served_request(key)] += 1
            log.debug("could not publish the record of a command on %s: %s", key, exc)

    def query_one(
        self, selector: str, typ: type[M], payload: Message | None = None, timeout_s: float = 2.0
    ) -> M | None:
        """First reply of a query decoded as ``typ``, or None (no reply, or undecodable)."""
        self._declared("queries", selector)
        for key, data in self.bus.query(selector, payload, timeout_s):
            try:
                return decode(data, typ, key)
            except DecodeError as exc:
                self.stats.decode_error(key, exc)
        return None

    # -- lifecycle ---------------------------------------------------------------------------------
    def activate(self) -> None:
        self._token = self.bus.declare_alive(keys.alive(self.service, self.instance))

    def tick(self, force: bool = False) -> None:
        """Publish Health when one second has passed since the last one."""
        now = time.monotonic()
        if force or now >= self._next_health:
            self._next_health = now + 1.0
            report = self.stats.report(self.clock.now_ns(), self.robot)
            self.bus.publish(keys.health(self.service, self.instance), report)

    def close(self) -> None:
        for h in self._handles:
            try:
                h.close()
            except Exception as exc:  # noqa: BLE001
                log.debug("closing a handle failed: %s", exc)
        self._handles.clear()
        if self._token is not None:
            self._token.close()
            self._token = None


MIN_RTF, MAX_RTF = 0.01, 100.0  # the range a clock's real-time factor is taken in for pacing
KEEPALIVE_S = (
    1.0  # wall seconds: a clock standing still (a stalled sim) still gets a tick this often
)


def run_periodic(
    period_s: float,
    step: Callable[[], None],
    stop: threading.Event,
    stats: HealthStats | None = None,
    clock: Clock | None = None,
) -> None:
    """Call ``step`` every ``period_s`` of ``clock`` time until ``stop``; count overruns
    instead of drifting. A clock with a ``real_time_factor()`` (sim or wall time) is read while
    waiting, so a tick is due when the clock says so whatever its speed did meanwhile (a sleep
    worked out once at RTF 0.01 would be 100 periods long, and the sim is back at RTF 1 within a
    second); a clock that stands still still gets a tick every ``KEEPALIVE_S`` of wall time.
    Without such a clock, wall time paces."""
    rtf = getattr(clock, "real_time_factor", None)
    if clock is None or not callable(rtf):
        _run_wall_paced(period_s, step, stop, stats)
        return
    period_ns = int(period_s * 1e9)
    due = clock.now_ns()
    while not stop.is_set():
        before = clock.now_ns()
        step()
        ticked = time.monotonic()
        now = clock.now_ns()
        if now >= due:  # a due tick (not a keepalive): the next is one period on
            due += period_ns
            if now >= due:  # the step, or a stall, took a whole period: no catching up
                if stats is not None and before > 0:  # (not the first clock message's jump)
                    stats.loop_overruns += 1
                due = now
        while not stop.is_set():
            now = clock.now_ns()
            if now >= due:
                break
            if due - now > period_ns:  # the clock went back (a replay restarted): tick now
                due = now
                break
            waited = time.monotonic() - ticked
            if waited >= max(period_s, KEEPALIVE_S):
                break
            factor = min(max(float(rtf()), MIN_RTF), MAX_RTF)
            stop.wait(max(0.0, min((due - now) / 1e9 / factor, period_s, KEEPALIVE_S - waited)))


def _run_wall_paced(
    period_s: float, step: Callable[[], None], stop: threading.Event, stats: HealthStats | None
) -> None:
    nxt = time.monotonic()
    while not stop.is_set():
        step()
        nxt += period_s
        delay = nxt - time.monotonic()
        if delay < 0:
            if stats is not None:
                stats.loop_overruns += 1
            nxt = time.monotonic()
            delay = 0
        stop.wait(delay)
