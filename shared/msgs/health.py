"""Health report every service publishes once a second."""

from __future__ import annotations

from typing import Literal

from shared.msgs.base import Message


class Health(Message, frozen=True, tag="Health/1"):
    service: str = ""
    instance: str = ""
    status: Literal["ok", "degraded", "error", "starting"] = "ok"
    detail: str = ""
    uptime_s: float = 0.0
    cpu_fraction: float = 0.0  # share of one core since the last report
    rss_mb: float = 0.0
    msgs_in: dict[str, int] = {}
    msgs_out: dict[str, int] = {}
    decode_errors: dict[str, int] = {}
    dropped: dict[str, int] = {}
    loop_overruns: int = 0
    callback_errors: dict[str, int] = {}  # exceptions raised by a key's callback (counted, not fatal)
    tick_errors: int = 0  # exceptions raised by the service's tick
    link: Literal["up", "down", "unknown"] = "unknown"  # the session's link to its router
    link_since_s: float = 0.0  # how long the link has been in that state
    link_outages: int = 0
