"""The one seam between services and the network: a ``Bus`` protocol, ``ZenohBus`` over
eclipse-zenoh, and ``InMemoryBus`` with the same semantics for tests.

Payloads are ``bytes`` (or a ``Message``, which is encoded). Subscribers receive
``(key, payload_bytes)``; decoding is the node's job (see ``shared.node``), so a malformed
payload never reaches an algorithm. Queryable handlers receive ``(key, payload_or_None)`` and
return ``None``, a payload (replied on the queried key) or an iterable of ``(key, payload)``.

ZenohBus handles the pitfalls measured in ``docs/zenoh-python-notes``: callback subscribers
(a full default FIFO stalls the whole session), BLOCK congestion control for everything but
sensor streams (``drop_ok=True``), explicit loopback endpoints, multicast and gossip scouting
off, and a client that waits with backoff (saying so once) until its router is up.
"""

from __future__ import annotations

import json
import logging
import re
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Protocol

from shared.codec import encode
from shared.keyexpr import _expr_regex, intersects, key_matches  # noqa: F401 - re-exported
from shared.msgs import Message
from shared.net import DEFAULT_ENDPOINT  # noqa: F401 - re-exported: shared.bus.DEFAULT_ENDPOINT

log = logging.getLogger("liftnav.bus")


Payload = bytes | Message
SubCallback = Callable[[str, bytes], None]
Reply = tuple[str, bytes]
QueryHandler = Callable[[str, bytes | None], Payload | Iterable[tuple[str, Payload]] | None]


class BusError(RuntimeError):
    """The bus could not do what was asked (no router, closed session, bad key)."""


_ENDPOINT = re.compile(
    r"^(tcp|udp|tls|quic)/(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.\-]+):(\d{1,5})$|^unixsock-stream/.+$"
)


def check_endpoint(endpoint: str) -> str:
    """``endpoint`` if it is a zenoh locator this project uses, else ValueError naming the fix."""
    m = _ENDPOINT.match(endpoint or "")
    if not m or (m.group(3) and not 0 < int(m.group(3)) < 65536):
        raise ValueError(
            f"invalid zenoh endpoint {endpoint!r} (fix: write PROTOCOL/HOST:PORT, "
            "e.g. tcp/127.0.0.1:7447)"
        )
    return endpoint


class Closeable(Protocol):
    def close(self) -> None: ...


class Bus(Protocol):
    """What a node needs from the network."""

    def publish(self, key: str, payload: Payload, *, drop_ok: bool = False) -> None: ...

    def subscribe(self, key_expr: str, callback: SubCallback) -> Closeable: ...

    def serve(self, key_expr: str, handler: QueryHandler) -> Closeable: ...

    def query(
        self, selector: str, payload: Payload | None = None, timeout_s: float = 2.0
    ) -> list[Reply]: ...

    def declare_alive(self, key: str) -> Closeable: ...

    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]: ...

    def close(self) -> None: ...


def _to_bytes(payload: Payload) -> bytes:
    if isinstance(payload, Message):
        return encode(payload)
    if isinstance(payload, (bytes, bytearray)):
        return bytes(payload)
    if isinstance(payload, memoryview):
        return payload.tobytes()
    raise TypeError(f"payload must be bytes or a Message, got {type(payload).__name__}")


def _handler_replies(key: str, result: object) -> list[tuple[str, bytes]]:
    if result is None:
        return []
    if isinstance(result, (bytes, bytearray, memoryview, Message)):
        return [(key, _to_bytes(result))]
    return [(k, _to_bytes(p)) for k, p in result]  # type: ignore[union-attr]


# ----------------------------------------------------------------------------------------------
@dataclass
class _Handle:
    on_close: Callable[[], None]
    closed: bool = False

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.on_close()

    def undeclare(self) -> None:
        self.close()


class InMemoryBus:
    """A process-local bus with zenoh's matching semantics; delivery is synchronous.

    Several ``InMemoryBus`` objects built on one ``InMemoryBus.Network`` see each other, as
    separate zenoh sessions on one router would.
    """

    class Network:
        def __init__(self) -> None:
            self.lock = threading.RLock()
            self.subs: list[tuple[str, SubCallback, _Handle]] = []
            self.queryables: list[tuple[str, QueryHandler, _Handle]] = []
            self.tokens: list[tuple[str, _Handle]] = []

    def __init__(self, network: InMemoryBus.Network | None = None) -> None:
        self.net = network or InMemoryBus.Network()
        self.published: list[tuple[str, bytes]] = []  # everything this bus published, for tests
        self._closed = False

    def _check(self) -> None:
        if self._closed:
            raise BusError("bus is closed")

    def publish(self, key: str, payload: Payload, *, drop_ok: bool = False) -> None:
        self._check()
        data = _to_bytes(payload)
        self.published.append((key, data))
        with self.net.lock:
            subs = [(e, cb) for e, cb, h in self.net.subs if not h.closed and intersects(key, e)]
        for _, cb in subs:
            cb(key, data)

    def subscribe(self, key_expr: str, callback: SubCallback) -> _Handle:
        self._check()
        entry: list = []

        def remove() -> None:
            with self.net.lock:
                self.net.subs[:] = [s for s in self.net.subs if s is not entry[0]]

        handle = _Handle(remove)
        item = (key_expr, callback, handle)
        entry.append(item)
        with self.net.lock:
            self.net.subs.append(item)
        return handle

    def serve(self, key_expr: str, handler: QueryHandler) -> _Handle:
        self._check()
        entry: list = []

        def remove() -> None:
            with self.net.lock:
                self.net.queryables[:] = [q for q in self.net.queryables if q is not entry[0]]

        handle = _Handle(remove)
        item = (key_expr, handler, handle)
        entry.append(item)
        with self.net.lock:
            self.net.queryables.append(item)
        return handle

    def query(
        self, selector: str, payload: Payload | None = None, timeout_s: float = 2.0
    ) -> list[Reply]:
        self._check()
        data = None if payload is None else _to_bytes(payload)
        with self.net.lock:
            targets = [
                (e, h)
                for e, h, hd in self.net.queryables
                if not hd.closed and intersects(selector, e)
            ]
        replies: list[Reply] = []
        for expr, handler in targets:
            key = selector if "*" not in selector else expr
            replies.extend(_handler_replies(key, handler(key, data)))
        return replies

    def declare_alive(self, key: str) -> _Handle:
        self._check()
        entry: list = []

        def remove() -> None:
            with self.net.lock:
                self.net.tokens[:] = [t for t in self.net.tokens if t is not entry[0]]

        handle = _Handle(remove)
        item = (key, handle)
        entry.append(item)
        with self.net.lock:
            self.net.tokens.append(item)
        return handle

    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        with self.net.lock:
            return sorted(
                {k for k, h in self.net.tokens if not h.closed and intersects(k, key_expr)}
            )

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> InMemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------
def zenoh_config(
    mode: str = "client",
    connect: Iterable[str] = (DEFAULT_ENDPOINT,),
    listen: Iterable[str] = (),
    connect_timeout_ms: int = 2000,
    auth_file: str | None = None,
):
    """A loopback-safe zenoh Config: explicit endpoints, multicast and gossip scouting off;
    a client's credentials from ``auth_file``, else the file ``LIFTNAV_ZENOH_AUTH`` names."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    if mode == "client":
        conf.insert_json5("connect/timeout_ms", str(connect_timeout_ms))
    from shared.security import client_security

    secure = client_security(auth_file)  # this client's credentials (shared.security)
    if secure is not None and mode != "router":
        conf.insert_json5("transport/auth/usrpwd", json.dumps(secure["usrpwd"]))
        if "tls" in secure:
            conf.insert_json5("transport/link/tls", json.dumps(secure["tls"]))
    return conf


class ZenohBus:
    """The real bus over an eclipse-zenoh session."""

    def __init__(self, session) -> None:
        import zenoh

        self._zenoh = zenoh
        self.session = session
        self._publishers: dict[tuple[str, bool], object] = {}
        self._lock = threading.Lock()
        self._handles: list[object] = []

    # -- opening --------------------------------------------------------------------------------
    @classmethod
    def connect(
        cls,
        endpoint: str = DEFAULT_ENDPOINT,
        *,
        wait_s: float | None = None,
        name: str = "",
        mode: str = "client",
        listen: Iterable[str] = (),
        stop: threading.Event | None = None,
        auth_file: str | None = None,
    ) -> ZenohBus:
        """Open a client session to the router at ``endpoint`` (with the credentials of
        ``auth_file`` or ``LIFTNAV_ZENOH_AUTH``, ``shared.security``).

        While the router is not up, retry with exponential backoff (0.1 s .. 2 s), logging
        once; give up with BusError after ``wait_s`` seconds (``None``: wait until ``stop``).
        """
        import zenoh

        check_endpoint(endpoint)
        start = time.monotonic()
        delay = 0.1
        said = False
        while True:
            try:
                conf = zenoh_config(
                    mode=mode,
                    connect=[endpoint] if endpoint else [],
                    listen=listen,
                    auth_file=auth_file,
                )
                return cls(zenoh.open(conf))
            except zenoh.ZError as exc:
                waited = time.monotonic() - start
                if (wait_s is not None and waited >= wait_s) or (
                    stop is not None and stop.is_set()
                ):
                    raise BusError(
                        f"no zenoh router at {endpoint} after {waited:.1f} s ({exc}); "
                        "start one with `liftnav router`"
                    ) from None
                if not said:
                    log.warning(
                        "%swaiting for zenoh router at %s (%s); retrying with backoff",
                        f"{name}: " if name else "",
                        endpoint,
                        exc,
                    )
                    said = True
                if stop is not None:
                    stop.wait(delay)
                else:
                    time.sleep(delay)
                delay = min(delay * 2, 2.0)

    def router_connected(self) -> bool:
        """Whether this client session has a router (the link state in every service's Health)."""
        return bool(self.router_ids())

    def router_ids(self) -> frozenset[str]:
        """The zenoh ids of the routers this session holds; a restarted router comes back with
        a new id, so a change shows an outage shorter than the link watch's sampling."""
        try:
            return frozenset(str(z) for z in self.session.info.routers_zid())
        except Exception:  # noqa: BLE001 - a closed session has no link
            return frozenset()

    @classmethod
    def peer(cls, listen: Iterable[str] = (), connect: Iterable[str] = ()) -> ZenohBus:
        import zenoh

        return cls(zenoh.open(zenoh_config(mode="peer", connect=connect, listen=listen)))

    # -- the Bus protocol -------------------------------------------------------------------------
    def publish(self, key: str, payload: Payload, *, drop_ok: bool = False) -> None:
        data = _to_bytes(payload)
        pub = self._publishers.get((key, drop_ok))
        if pub is None:
            with self._lock:
                pub = self._publishers.get((key, drop_ok))
                if pub is None:
                    cc = (
                        self._zenoh.CongestionControl.DROP
                        if drop_ok
                        else self._zenoh.CongestionControl.BLOCK
                    )
                    pub = self.session.declare_publisher(key, congestion_control=cc)
                    self._publishers[(key, drop_ok)] = pub
        pub.put(data)

    def matching(self, key: str, drop_ok: bool = False) -> bool:
        """Whether a subscriber for ``key`` exists (lets tests wait instead of sleeping)."""
        self.publish_declare(key, drop_ok)
        return bool(self._publishers[(key, drop_ok)].matching_status.matching)

    def publish_declare(self, key: str, drop_ok: bool = False) -> None:
        if (key, drop_ok) not in self._publishers:
            cc = (
                self._zenoh.CongestionControl.DROP
                if drop_ok
                else self._zenoh.CongestionControl.BLOCK
            )
            with self._lock:
                self._publishers.setdefault(
                    (key, drop_ok), self.session.declare_publisher(key, congestion_control=cc)
                )

    def subscribe(self, key_expr: str, callback: SubCallback) -> Closeable:
        def on_sample(sample) -> None:
            try:
                callback(str(sample.key_expr), sample.payload.to_bytes())
            except Exception:  # noqa: BLE001 - a failing callback must not kill zenoh's thread
                log.exception("subscriber callback for %s failed", key_expr)

        sub = self.session.declare_subscriber(key_expr, on_sample)
        self._handles.append(sub)
        return _Handle(sub.undeclare)

    def serve(self, key_expr: str, handler: QueryHandler) -> Closeable:
        def on_query(query) -> None:
            key = str(query.key_expr)
            reply_key = key if "*" not in key else key_expr
            try:
                payload = query.payload.to_bytes() if query.payload is not None else None
                for k, data in _handler_replies(reply_key, handler(key, payload)):
                    query.reply(k, data)
            except Exception as exc:  # noqa: BLE001 - answer with an error instead of silence
                log.exception("queryable %s failed", key_expr)
                try:
                    query.reply_err(f"{type(exc).__name__}: {exc}")
                except Exception:  # noqa: BLE001
                    log.debug("could not send error reply on %s", key)
            finally:
                query.drop()

        q = self.session.declare_queryable(key_expr, on_query)
        self._handles.append(q)
        return _Handle(q.undeclare)

    def query(
        self, selector: str, payload: Payload | None = None, timeout_s: float = 2.0
    ) -> list[Reply]:
        kwargs = {"timeout": timeout_s}
        if payload is not None:
            kwargs["payload"] = _to_bytes(payload)
        replies: list[Reply] = []
        for reply in self.session.get(selector, **kwargs):
            if reply.ok is not None:
                replies.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
            else:
                log.warning("query %s: error reply %s", selector, reply.err.payload.to_string())
        return replies

    def declare_alive(self, key: str) -> Closeable:
        tok = self.session.liveliness().declare_token(key)
        return _Handle(tok.undeclare)

    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        keys = set()
        for reply in self.session.liveliness().get(key_expr, timeout=timeout_s):
            if reply.ok is not None:
                keys.add(str(reply.ok.key_expr))
        return sorted(keys)

    def close(self) -> None:
        for pub in self._publishers.values():
            try:
                pub.undeclare()
            except Exception:  # noqa: BLE001
                log.debug("publisher undeclare failed during close")
        self._publishers.clear()
        try:
            self.session.close()
        except Exception as exc:  # noqa: BLE001
            log.warning("zenoh session close failed: %s", exc)

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_router(
    endpoint: str = DEFAULT_ENDPOINT,
    stop: threading.Event | None = None,
    config_file: str | None = None,
    connect: Iterable[str] = (),
    security_file: str | None = None,
) -> None:
    """Run a zenoh router (router mode) listening on ``endpoint`` until ``stop`` is set;
    ``connect``: other routers to link to (a robot's router to its building's), retried for as
    long as the router runs, so a link that drops comes back by itself; ``security_file`` (else
    the file ``LIFTNAV_ZENOH_ROUTER`` names): authentication and access rules."""
    import zenoh

    if config_file:
        conf = zenoh.Config.from_file(config_file)
        conf.insert_json5("mode", '"router"')
        if endpoint:
            conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    else:
        conf = zenoh_config(mode="router", connect=[], listen=[endpoint])
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
        conf.insert_json5(
            "connect/timeout_ms", "-1"
        )  # keep trying: the other router may come later
        conf.insert_json5("connect/exit_on_failure", "false")
        conf.insert_json5(
            "connect/retry",
            json.dumps({"period_init_ms": 250, "period_max_ms": 2000, "period_increase_factor": 2}),
        )
    from shared.security import router_security

    # user-password authentication and access rules (shared.security)
    secure = router_security(security_file)
    if secure is not None:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(secure["usrpwd"]))
        conf.insert_json5("access_control", json.dumps(secure["access_control"]))
        if "tls" in secure:
            conf.insert_json5("transport/link/tls", json.dumps(secure["tls"]))
    session = zenoh.open(conf)
    log.info(
        "zenoh router listening on %s%s",
        endpoint or f"the endpoints of {config_file}",
        " (authenticated clients, access rules)" if secure is not None else "",
    )
    stop = stop or threading.Event()
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
