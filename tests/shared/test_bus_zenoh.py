"""ZenohBus over a real router process on loopback (the `router` fixture)."""

from __future__ import annotations

import threading
import time

import pytest

from shared.bus import BusError, ZenohBus
from shared.codec import decode
from shared.msgs import Odometry, Pose2D
from tests.conftest import free_port


def _wait(pred, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_pub_sub_query_liveliness_between_two_sessions(router):
    a = ZenohBus.connect(router, wait_s=10)
    b = ZenohBus.connect(router, wait_s=10)
    try:
        got: list[tuple[str, bytes]] = []
        lock = threading.Lock()

        def on(k, p):
            with lock:
                got.append((k, p))

        b.subscribe("liftnav/*/sensor/**", on)
        assert _wait(lambda: a.matching("liftnav/r1/sensor/odom"))
        for i in range(100):
            a.publish("liftnav/r1/sensor/odom", Odometry(pose=Pose2D(float(i), 0, 0)))
        a.publish("liftnav/r1/cmd/vel", b"not matched")
        assert _wait(lambda: len(got) == 100)
        assert [decode(p, Odometry).pose.x for _, p in got] == [
            float(i) for i in range(100)
        ]  # in order, none lost
        assert {k for k, _ in got} == {"liftnav/r1/sensor/odom"}

        b.serve(
            "liftnav/building/gdc/map/*",
            lambda k, p: [
                ("liftnav/building/gdc/map/2", b"m2"),
                ("liftnav/building/gdc/map/3", b"m3"),
            ],
        )
        b.serve("liftnav/r1/nav/goal", lambda k, p: b"echo:" + (p or b""))
        time.sleep(0.2)
        assert sorted(a.query("liftnav/building/gdc/map/*")) == [
            ("liftnav/building/gdc/map/2", b"m2"),
            ("liftnav/building/gdc/map/3", b"m3"),
        ]
        assert a.query("liftnav/r1/nav/goal", b"g") == [("liftnav/r1/nav/goal", b"echo:g")]

        tok = b.declare_alive("liftnav/alive/test/r1")
        assert _wait(lambda: a.alive("liftnav/alive/**") == ["liftnav/alive/test/r1"])
        tok.close()
        assert _wait(lambda: a.alive("liftnav/alive/**") == [])
    finally:
        a.close()
        b.close()


def test_a_failing_callback_does_not_stop_delivery(router):
    a = ZenohBus.connect(router, wait_s=10)
    b = ZenohBus.connect(router, wait_s=10)
    try:
        got = []

        def bad(k, p):
            got.append(p)
            raise RuntimeError("boom")

        b.subscribe("liftnav/t", bad)
        assert _wait(lambda: a.matching("liftnav/t"))
        a.publish("liftnav/t", b"1")
        a.publish("liftnav/t", b"2")
        assert _wait(lambda: got == [b"1", b"2"])
    finally:
        a.close()
        b.close()


def test_connect_without_router_gives_up_with_one_clear_error():
    t0 = time.monotonic()
    with pytest.raises(BusError) as e:
        ZenohBus.connect(f"tcp/127.0.0.1:{free_port()}", wait_s=0.5)
    assert "liftnav router" in str(e.value)
    assert time.monotonic() - t0 < 15
