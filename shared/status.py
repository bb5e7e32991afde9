"""``liftnav status``: every live service (liveliness token) with its latest Health.

``StatusCollector(bus)`` subscribes ``liftnav/health/**`` at once; ``rows(alive)`` joins the
latest Health per (service, instance) with the liveliness tokens; ``format_table(rows)`` prints.
A service with a token but no Health yet shows as ``starting``; one that sends Health without a
token (it lost its session) shows ``alive: no``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from shared import keys
from shared.bus import Bus
from shared.codec import DecodeError, decode
from shared.msgs import Health


@dataclass(frozen=True)
class ServiceRow:
    service: str
    instance: str
    alive: bool
    health: Health | None

    @property
    def status(self) -> str:
        return self.health.status if self.health is not None else "starting"


def _split(key: str, prefix: str) -> tuple[str, str] | None:
    parts = key.split("/")
    base = prefix.rstrip("/*").split("/")
    if parts[: len(base)] != base or len(parts) != len(base) + 2:
        return None
    return parts[len(base)], parts[len(base) + 1]


class StatusCollector:
    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.latest: dict[tuple[str, str], Health] = {}
        self.bad_payloads = 0
        self._lock = threading.Lock()
        self._sub = bus.subscribe(keys.health_all(), self._on_health)

    def _on_health(self, key: str, payload: bytes) -> None:
        try:
            h = decode(payload, Health, key)
        except DecodeError:
            self.bad_payloads += 1
            return
        with self._lock:
            self.latest[(h.service, h.instance)] = h

    def alive(self, timeout_s: float = 1.0) -> list[tuple[str, str]]:
        out = []
        for k in self.bus.alive(keys.alive_all(), timeout_s):
            si = _split(k, keys.alive_all())
            if si is not None:
                out.append(si)
        return out

    def rows(self, alive: list[tuple[str, str]] | None = None) -> list[ServiceRow]:
        alive_set = set(self.alive() if alive is None else alive)
        with self._lock:
            latest = dict(self.latest)
        names = sorted(alive_set | set(latest))
        return [ServiceRow(s, i, (s, i) in alive_set, latest.get((s, i))) for s, i in names]

    def close(self) -> None:
        self._sub.close()


def format_table(rows: list[ServiceRow]) -> str:
    head = (
        "service",
        "instance",
        "alive",
        "status",
        "uptime_s",
        "cpu_%",
        "rss_mb",
        "in",
        "out",
        "decode_err",
        "dropped",
        "overruns",
        "detail",
    )
    table = [head]
    for r in rows:
        h = r.health
        if h is None:
            table.append(
                (r.service, r.instance, "yes" if r.alive else "no", r.status)
                + ("-",) * 8
                + ("no Health yet",)
            )
            continue
        table.append(
            (
                r.service,
                r.instance,
                "yes" if r.alive else "no",
                h.status,
                f"{h.uptime_s:.0f}",
                f"{100 * h.cpu_fraction:.1f}",
                f"{h.rss_mb:.0f}",
                str(sum(h.msgs_in.values())),
                str(sum(h.msgs_out.values())),
                str(sum(h.decode_errors.values())),
                str(sum(h.dropped.values())),
                str(h.loop_overruns),
                h.detail[:60],
            )
        )
    widths = [max(len(row[c]) for row in table) for c in range(len(head))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in table
    ]
    if not rows:
        lines.append("(no live services)")
    return "\n".join(lines)
