"""InMemoryBus: zenoh's key-expression semantics, queryables, liveliness, several buses on one
Network."""

from __future__ import annotations

import pytest

from shared.bus import BusError, InMemoryBus, intersects
from shared.codec import decode
from shared.msgs import Odometry, Pose2D


@pytest.mark.parametrize(
    ("key", "expr", "match"),
    [
        ("liftnav/r1/sensor/scan", "liftnav/r1/sensor/scan", True),
        ("liftnav/r1/sensor/scan", "liftnav/*/sensor/scan", True),
        ("liftnav/r1/sensor/scan", "liftnav/*/scan", False),
        ("liftnav/r1/sensor/scan", "liftnav/**", True),
        ("liftnav/r1/sensor/scan", "liftnav/**/scan", True),
        ("liftnav/r1/sensor/scan", "**/scan", True),
        ("liftnav", "liftnav/**", True),  # '**' matches zero chunks
        ("liftnav/r1", "liftnav/*/x", False),
        ("liftnav/r1/sensor/scan", "liftnav/r1/sensor", False),
        ("liftnav/r1/sensor/scan", "liftnav/r$*/sensor/scan", True),
        ("liftnav/x1/sensor/scan", "liftnav/r$*/sensor/scan", False),
    ],
)
def test_key_expression_matching(key, expr, match):
    assert intersects(key, expr) is match
    assert intersects(expr, key) is match


def test_two_wildcard_expressions_intersect_like_zenoh():
    assert intersects("liftnav/*/sensor/**", "liftnav/r1/**")
    assert intersects("a/**/c", "a/b/*")
    assert not intersects("a/*/c", "a/*/d")


def test_several_buses_on_one_network_see_each_other():
    net = InMemoryBus.Network()
    a, b, c = InMemoryBus(net), InMemoryBus(net), InMemoryBus()
    got: list[tuple[str, bytes]] = []
    b.subscribe("liftnav/*/sensor/**", lambda k, p: got.append((k, p)))
    c.subscribe("liftnav/**", lambda k, p: got.append(("other", p)))
    a.publish("liftnav/r1/sensor/odom", Odometry(pose=Pose2D(1, 2, 3)))
    a.publish("liftnav/r1/cmd/vel", b"x")
    assert [k for k, _ in got] == ["liftnav/r1/sensor/odom"]
    assert decode(got[0][1], Odometry).pose == Pose2D(1, 2, 3)
    assert a.published[-1] == ("liftnav/r1/cmd/vel", b"x")


def test_unsubscribe_stops_delivery():
    bus = InMemoryBus()
    got = []
    h = bus.subscribe("k/**", lambda k, p: got.append(p))
    bus.publish("k/a", b"1")
    h.close()
    bus.publish("k/a", b"2")
    assert got == [b"1"]


def test_queryables_answer_payload_list_or_nothing():
    net = InMemoryBus.Network()
    server, client = InMemoryBus(net), InMemoryBus(net)
    server.serve(
        "liftnav/building/gdc/map/*",
        lambda k, p: [(f"liftnav/building/gdc/map/{f}", f.encode()) for f in ("2", "3")],
    )
    server.serve("liftnav/r1/nav/goal", lambda k, p: b"ok:" + (p or b""))
    server.serve("liftnav/r1/silent", lambda k, p: None)
    assert client.query("liftnav/building/gdc/map/*") == [
        ("liftnav/building/gdc/map/2", b"2"),
        ("liftnav/building/gdc/map/3", b"3"),
    ]
    assert client.query("liftnav/r1/nav/goal", b"g1") == [("liftnav/r1/nav/goal", b"ok:g1")]
    assert client.query("liftnav/r1/silent") == []
    assert client.query("liftnav/nothing/here") == []


def test_liveliness_tokens_come_and_go():
    net = InMemoryBus.Network()
    a, b = InMemoryBus(net), InMemoryBus(net)
    t1 = a.declare_alive("liftnav/alive/nav/r1")
    a.declare_alive("liftnav/alive/recorder/r1")
    assert b.alive("liftnav/alive/**") == ["liftnav/alive/nav/r1", "liftnav/alive/recorder/r1"]
    t1.close()
    assert b.alive("liftnav/alive/*/r1") == ["liftnav/alive/recorder/r1"]


def test_closed_bus_refuses_to_publish():
    bus = InMemoryBus()
    bus.close()
    with pytest.raises(BusError):
        bus.publish("a", b"x")
