"""liftnav status: live services joined with their latest Health (InMemoryBus)."""

from __future__ import annotations

from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.node import Node
from shared.status import StatusCollector, format_table


def test_rows_join_liveliness_and_health():
    net = InMemoryBus.Network()
    col = StatusCollector(InMemoryBus(net))
    nav = Node(InMemoryBus(net), "nav", "r1", ManualClock(5))
    nav.activate()
    nav.stats.msgs_in["liftnav/r1/sensor/scan"] += 40
    nav.stats.msgs_out["liftnav/r1/cmd/vel"] += 20
    nav.stats.decode_errors["liftnav/r1/sensor/scan"] += 2
    nav.stats.dropped["liftnav/r1/sensor/scan"] += 3
    nav.stats.set_status("degraded", "no map yet")
    nav.tick(force=True)
    rec = Node(InMemoryBus(net), "recorder", "r1")
    rec.activate()  # alive, no Health yet
    ghost = Node(InMemoryBus(net), "ghost", "r9")
    ghost.tick(force=True)  # Health but no token
    rows = {(r.service, r.instance): r for r in col.rows()}
    assert set(rows) == {("nav", "r1"), ("recorder", "r1"), ("ghost", "r9")}
    assert rows[("nav", "r1")].alive and rows[("nav", "r1")].status == "degraded"
    assert rows[("recorder", "r1")].status == "starting" and rows[("recorder", "r1")].health is None
    assert not rows[("ghost", "r9")].alive
    table = format_table(col.rows())
    line = next(x for x in table.splitlines() if x.startswith("nav"))
    cells = line.split()
    assert cells[:4] == ["nav", "r1", "yes", "degraded"]
    assert cells[7:12] == ["40", "20", "2", "3", "0"]
    assert "no map yet" in line
    assert "(no live services)" in format_table([])


def test_bad_health_payload_is_counted_not_fatal():
    net = InMemoryBus.Network()
    col = StatusCollector(InMemoryBus(net))
    InMemoryBus(net).publish("liftnav/health/x/y", b"\xc1")
    assert col.bad_payloads == 1 and col.rows() == []
