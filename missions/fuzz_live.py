"""``liftnav demo --fuzz N``: bad payloads on every key the services read while the mission runs.

A thread sends ``N`` payloads from ``shared.fuzz_payloads`` (random bytes, mutated messages,
decodable ones with bad values, compression bombs, other types), round-robin over every key a
service subscribes to or serves, at ``rate`` per second, as publications or (served keys) as
queries. Only payloads that the receiving side's decoder refuses are sent: a mutated message
that still decodes into a legal one would be a real command (a cancel, a velocity, a goal), and
no robot can tell a plausible lie from the truth. Beside it the thread samples supervisord every
second and counts each program that exited (its pid changed or it left RUNNING): the figure
that must stay 0.
"""

from __future__ import annotations

import threading
import time
from collections import Counter

import numpy as np

from shared.codec import DecodeError, decode
from shared.deploy import Deployment, program_states
from shared.fuzz_payloads import BadPayloads, inputs

QUERY_TIMEOUT_S = 0.3  # a served key that answers a bad query at all answers at once


class LiveFuzz:
    """Sends the bad payloads from its own thread; ``close()`` stops it and gives the figures."""

    def __init__(self, bus, d: Deployment, building, n: int, rate: float, seed: int) -> None:
        self.bus, self.d, self.n, self.rate = bus, d, n, rate
        self.targets = inputs(d.robots[0], building.name, sorted(building.elevators))
        self.gen = BadPayloads(np.random.default_rng(seed))
        self.sent: Counter[str] = Counter()
        self.skipped_decodable = 0
        self.publish_errors = 0
        self.exits: Counter[str] = Counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fuzz", daemon=True)
        self._pids: dict[str, int] = {}

    def start(self) -> None:
        self._pids = self._running_pids()
        self._thread.start()

    def close(self) -> dict:
        self._stop.set()
        self._thread.join(timeout=10)
        self._sample_exits()
        return {
            "sent": sum(self.sent.values()),
            "sent_by_kind": dict(self.sent),
            "targets": len(self.targets),
            "skipped_decodable": self.skipped_decodable,
            "publish_errors": self.publish_errors,
            "service_exits": sum(self.exits.values()),
            "exits_by_program": dict(self.exits),
        }

    def _run(self) -> None:
        t0 = time.monotonic()
        last_sample = t0
        cases = self.gen.cases(self.targets, 10 * self.n)  # enough after the skipped ones
        for case in cases:
            if self._stop.is_set() or sum(self.sent.values()) >= self.n:
                break
            if _decodes(case):
                self.skipped_decodable += 1
                continue
            self._send(case)
            self.sent[case.kind] += 1
            now = time.monotonic()
            if now - last_sample >= 1.0:
                self._sample_exits()
                last_sample = now
            ahead = t0 + sum(self.sent.values()) / self.rate - now
            if ahead > 0:
                self._stop.wait(ahead)

    def _send(self, case) -> None:
        try:
            if case.target.query:
                self.bus.query(case.target.key, case.payload, timeout_s=QUERY_TIMEOUT_S)
            else:
                self.bus.publish(case.target.key, case.payload)
        except Exception:  # noqa: BLE001 - a refused send is the bus's business, count it
            self.publish_errors += 1

    def _running_pids(self) -> dict[str, int]:
        states = program_states(self.d) or {}
        return {name: pid for name, (state, pid) in states.items() if state == "RUNNING"}

    def _sample_exits(self) -> None:
        states = program_states(self.d) or {}
        for name, pid in self._pids.items():
            state, now_pid = states.get(name, ("GONE", 0))
            if state != "RUNNING" or now_pid != pid:
                self.exits[name] += 1
        self._pids = {n: p for n, (s, p) in states.items() if s == "RUNNING"}


def _decodes(case) -> bool:
    """Whether the receiving service would accept the payload as a legal message (a query with
    no payload is one: ``Node.serve`` hands it on as a request without arguments, and on
    ``task/cancel`` that is the operator's stop)."""
    if case.target.query and not case.payload:
        return True
    try:
        decode(case.payload, case.target.typ, case.target.key)
    except DecodeError:
        return False
    return True
