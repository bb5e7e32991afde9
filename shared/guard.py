"""The runner's tick loop: exceptions are counted instead of ending the service, and the link
to the router is watched.

``run_guarded`` ticks a service at its period; after
``max_failed`` failing ticks in a row it reports "error" and returns 1 (supervisord restarts the
process). Once a second it asks the bus whether a router is connected: the link state goes into
Health, and after an outage the service's ``on_reconnect()`` (if it has one) re-fetches what it
holds as latched state (maps, transforms, the building).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from shared.health import ErrorLog
from shared.node import run_periodic


class LinkWatch:
    """Router link state of a client bus, sampled at most once a second. A router that restarts
    between two samples is seen by its new id and counts as an outage too."""

    def __init__(self, bus: Any, stats: Any, log: logging.Logger) -> None:
        self.bus, self.stats, self.log = bus, stats, log
        self._next = 0.0
        self._ids: frozenset[str] = frozenset()
        ids = getattr(bus, "router_ids", None)
        probe = getattr(bus, "router_connected", None)
        if callable(ids):
            self._probe = ids
        elif callable(probe):
            self._probe = lambda: frozenset({"router"}) if probe() else frozenset()
        else:
            self._probe = None

    def check(self, service: Any) -> None:
        now = time.monotonic()
        if self._probe is None or now < self._next:
            return
        self._next = now + 1.0
        ids, before_ids = self._probe(), self._ids
        self._ids = ids
        up, before = bool(ids), self.stats.link_up
        missed = bool(up and before and before_ids and not ids & before_ids)
        if up == before and not missed:
            return
        if missed:
            self.stats.set_link(False)
            self.log.warning("the router restarted (outage %d)", self.stats.link_outages)
        self.stats.set_link(up)
        if before is None:
            return
        if not up:
            self.log.warning("lost the router link (outage %d)", self.stats.link_outages)
            return
        self.log.info("router link back after an outage")
        hook = getattr(service, "on_reconnect", None)
        if callable(hook):
            hook()


def run_guarded(
    service: Any,
    bus: Any,
    period_s: float,
    stop: threading.Event,
    max_failed: int,
    log: logging.Logger,
    clock: Any = None,
) -> int:
    """Tick ``service`` every ``period_s`` of ``clock`` time (sim seconds on sim time; wall
    seconds without a clock) until ``stop``; 0 on a clean stop, 1 after ``max_failed`` bad ticks
    in a row."""
    stats = service.node.stats
    errors = ErrorLog(log)
    link = LinkWatch(bus, stats, log)
    failed_in_row = 0
    result = 0

    def step() -> None:
        nonlocal failed_in_row, result
        try:
            service.tick()
            link.check(service)
            failed_in_row = 0
        except Exception as exc:  # noqa: BLE001 - counted and logged; a bug must not end the robot's service
            stats.tick_errors += 1
            failed_in_row += 1
            errors.error("tick", stats.tick_errors, exc)
            if failed_in_row >= max_failed:
                stats.set_status(
                    "error", f"{failed_in_row} ticks failed in a row: {type(exc).__name__}: {exc}"
                )
                service.node.tick(force=True)
                log.error("%d ticks failed in a row: exiting for a restart", failed_in_row)
                result = 1
                stop.set()

    run_periodic(period_s, step, stop, stats, clock)
    return result
