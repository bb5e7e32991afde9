"""The live fuzz of ``liftnav demo --fuzz`` on an InMemoryBus: it sends only payloads the
receiver refuses, to every key the services read, at its rate, and counts programs that exit."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

import missions.fuzz_live as fuzz_live
from missions.fuzz_live import LiveFuzz
from shared.bus import InMemoryBus
from shared.codec import DecodeError, decode
from shared.fuzz_payloads import inputs
from tests.conftest import wait_until

BUILDING = SimpleNamespace(name="b1", elevators={"A": None, "B": None})


class Supervisor:
    """program_states as supervisord would give it; ``restart(name)`` changes the pid."""

    def __init__(self) -> None:
        self.states = {"nav": ("RUNNING", 100), "hw_bridge": ("RUNNING", 101)}

    def __call__(self, d):
        return dict(self.states)

    def restart(self, name: str) -> None:
        self.states[name] = ("RUNNING", self.states[name][1] + 1000)


@pytest.fixture
def supervisor(monkeypatch):
    sup = Supervisor()
    monkeypatch.setattr(fuzz_live, "program_states", sup)
    return sup


def _listen(sender: InMemoryBus, net) -> list[tuple[str, bytes]]:
    got: list[tuple[str, bytes]] = []
    rx = InMemoryBus(net)
    rx.subscribe("liftnav/**", lambda key, payload: got.append((key, bytes(payload))))
    for t in inputs("r1", "b1", ["A", "B"]):
        if t.query:
            rx.serve(t.key, lambda key, payload: got.append((key, bytes(payload or b""))))
    return got


def test_every_payload_sent_is_one_its_receiver_refuses(supervisor) -> None:
    net = InMemoryBus.Network()
    bus = InMemoryBus(net)
    got = _listen(bus, net)
    d = SimpleNamespace(robots=("r1",))
    fuzz = LiveFuzz(bus, d, BUILDING, n=300, rate=5000.0, seed=3)
    fuzz.start()
    wait_until(lambda: len(got) >= 300, timeout_s=20)
    report = fuzz.close()
    assert report["sent"] == 300 and report["publish_errors"] == 0
    assert report["service_exits"] == 0
    assert set(report["sent_by_kind"]) == {
        "random_bytes",
        "mutated",
        "bad_values",
        "bomb",
        "wrong_type",
    }
    types = {t.key: t.typ for t in inputs("r1", "b1", ["A", "B"])}
    assert {k for k, _ in got} == set(types)  # every key a service reads
    queried = {t.key for t in inputs("r1", "b1", ["A", "B"]) if t.query}
    for key, payload in got:
        assert payload or key not in queried  # an empty query is a request without arguments
        with pytest.raises(DecodeError):
            decode(payload, types[key], key)


def test_it_keeps_its_rate_and_counts_a_program_that_exits(supervisor) -> None:
    bus = InMemoryBus(InMemoryBus.Network())
    fuzz = LiveFuzz(bus, SimpleNamespace(robots=("r1",)), BUILDING, n=1000, rate=50.0, seed=4)
    t0 = time.monotonic()
    fuzz.start()
    time.sleep(1.5)
    supervisor.restart("nav")
    time.sleep(1.5)
    report = fuzz.close()
    assert 100 <= report["sent"] <= 200  # 50 a second for 3 s
    assert report["exits_by_program"] == {"nav": 1}
    assert time.monotonic() - t0 < 5


def test_an_empty_query_counts_as_a_legal_request_and_is_not_sent() -> None:
    """``Node.serve`` hands an empty query on as a request without arguments (on task/cancel:
    the operator's stop), so the fuzz must not send one; an empty publication is refused."""
    from shared import keys
    from shared.fuzz_payloads import Case, Target
    from shared.msgs import LaserScan, TaskCancel

    cancel = Target(keys.task_cancel("r1"), TaskCancel, query=True)
    scan = Target(keys.scan("r1"), LaserScan)
    assert fuzz_live._decodes(Case(cancel, "mutated", b""))
    assert not fuzz_live._decodes(Case(scan, "mutated", b""))
    assert not fuzz_live._decodes(Case(cancel, "random_bytes", b"\x81\xa1x"))
