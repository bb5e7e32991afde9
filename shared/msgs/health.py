"""Health report every service publishes once a second."""

from __future__ import annotations

from typing import ClassVar, Literal

from shared.msgs.base import Message
from shared.msgs.rules import key_ids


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

    RULES: ClassVar[tuple] = (*key_ids("service", "instance"),)
