"""Per-node counters and the Health message every service publishes once a second."""

from __future__ import annotations

import logging
import os
import time
from collections import defaultdict
from dataclasses import dataclass, field

from shared.msgs import Header, Health

log = logging.getLogger("liftnav.health")


class ErrorLog:
    """Logs the first exception of a place (a tick, a key's callback) with its traceback, then
    one summary line per ``summary_s`` with the count: a callback failing at 20 Hz neither kills
    the service nor floods its log."""

    def __init__(self, log: logging.Logger, summary_s: float = 10.0) -> None:
        self.log, self.summary_s = log, summary_s
        self._seen: dict[
            str, tuple[int, float]
        ] = {}  # place -> (count at last log, time of last log)

    def error(self, place: str, count: int, exc: BaseException) -> None:
        last = self._seen.get(place)
        now = time.monotonic()
        if last is None:
            self.log.error("%s failed: %s: %s", place, type(exc).__name__, exc, exc_info=exc)
            self._seen[place] = (count, now)
        elif now - last[1] >= self.summary_s:
            self.log.error(
                "%s failed %d more times in %.0f s (last: %s: %s)",
                place,
                count - last[0],
                now - last[1],
                type(exc).__name__,
                exc,
            )
            self._seen[place] = (count, now)


@dataclass
class HealthStats:
    """Counters a node keeps; ``report()`` turns them into a Health message."""

    service: str
    instance: str
    msgs_in: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    msgs_out: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    decode_errors: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    dropped: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    callback_errors: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    loop_overruns: int = 0
    tick_errors: int = 0
    link_up: bool | None = None  # router link (None: not known yet)
    link_outages: int = 0
    _link_since: float = field(default_factory=time.monotonic)
    devices: dict = field(default_factory=dict)  # role -> DeviceHealth (hw_bridge drivers)
    status: str = "ok"
    detail: str = ""
    _started: float = field(default_factory=time.monotonic)
    _last_cpu: float = field(default_factory=lambda: _cpu_s())
    _last_wall: float = field(default_factory=time.monotonic)
    _last_error_log: dict[str, float] = field(default_factory=dict)

    def decode_error(self, key: str, error: Exception) -> None:
        """Count a DecodeError and log it at most once per key per second."""
        self.decode_errors[key] += 1
        now = time.monotonic()
        if now - self._last_error_log.get(key, -1e9) >= 1.0:
            self._last_error_log[key] = now
            log.warning(
                "%s/%s: %s (%d so far)", self.service, self.instance, error, self.decode_errors[key]
            )

    def set_link(self, up: bool) -> None:
        if self.link_up and not up:
            self.link_outages += 1
        self.link_up = up
        self._link_since = time.monotonic()

    def set_status(self, status: str, detail: str = "") -> None:
        if (status, detail) != (self.status, self.detail) and status != "ok":
            log.warning("%s/%s: %s: %s", self.service, self.instance, status, detail)
        self.status, self.detail = status, detail

    def report(self, stamp_ns: int, robot: str = "") -> Health:
        wall = time.monotonic()
        cpu = _cpu_s()
        frac = (cpu - self._last_cpu) / max(wall - self._last_wall, 1e-6)
        self._last_cpu, self._last_wall = cpu, wall
        return Health(
            header=Header(stamp_ns=stamp_ns, frame="", robot=robot),
            service=self.service,
            instance=self.instance,
            status=self.status,  # type: ignore[arg-type]
            detail=self.detail,
            uptime_s=wall - self._started,
            cpu_fraction=frac,
            rss_mb=_rss_mb(),
            msgs_in=dict(self.msgs_in),
            msgs_out=dict(self.msgs_out),
            decode_errors=dict(self.decode_errors),
            dropped=dict(self.dropped),
            loop_overruns=self.loop_overruns,
            callback_errors=dict(self.callback_errors),
            tick_errors=self.tick_errors,
            link="unknown" if self.link_up is None else ("up" if self.link_up else "down"),
            link_since_s=wall - self._link_since,
            link_outages=self.link_outages,
            devices=dict(self.devices),
        )


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return 0.0
