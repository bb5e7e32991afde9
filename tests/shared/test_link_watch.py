"""The link watch: outages from the router link state, including a restart between samples."""

from __future__ import annotations

import logging

from shared.guard import LinkWatch
from shared.health import HealthStats


class _Bus:
    def __init__(self) -> None:
        self.ids: frozenset[str] = frozenset()

    def router_ids(self) -> frozenset[str]:
        return self.ids


class _Service:
    reconnects = 0

    def on_reconnect(self) -> None:
        self.reconnects += 1


def _watch(bus: _Bus) -> tuple[LinkWatch, HealthStats, _Service]:
    stats = HealthStats(service="s", instance="r1")
    return LinkWatch(bus, stats, logging.getLogger("test")), stats, _Service()


def _sample(watch: LinkWatch, service: _Service) -> None:
    watch._next = 0.0  # the next sample now, not a second later
    watch.check(service)


def test_a_lost_and_regained_link_is_one_outage_and_one_refetch():
    bus = _Bus()
    watch, stats, service = _watch(bus)
    bus.ids = frozenset({"a"})
    _sample(watch, service)
    assert stats.link_up is True and stats.link_outages == 0 and service.reconnects == 0
    bus.ids = frozenset()
    _sample(watch, service)
    assert stats.link_up is False and stats.link_outages == 1
    bus.ids = frozenset({"b"})
    _sample(watch, service)
    assert stats.link_up is True and stats.link_outages == 1 and service.reconnects == 1


def test_a_router_restarted_between_two_samples_counts_as_an_outage():
    bus = _Bus()
    watch, stats, service = _watch(bus)
    bus.ids = frozenset({"a"})
    _sample(watch, service)
    bus.ids = frozenset({"b"})  # the down time fell between the samples
    _sample(watch, service)
    assert stats.link_up is True and stats.link_outages == 1 and service.reconnects == 1
    _sample(watch, service)  # the same router: nothing new
    assert stats.link_outages == 1 and service.reconnects == 1


def test_a_second_router_joining_is_not_an_outage():
    bus = _Bus()
    watch, stats, service = _watch(bus)
    bus.ids = frozenset({"a"})
    _sample(watch, service)
    bus.ids = frozenset({"a", "b"})
    _sample(watch, service)
    assert stats.link_outages == 0 and service.reconnects == 0
