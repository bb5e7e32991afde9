"""Router + two processes exchanging every message type over real zenoh; malformed payloads on a
live key do not crash the subscriber."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode, decode_any
from shared.msgs import ALL_MESSAGE_TYPES, Health
from shared.net import wait_until
from shared.sample_traffic import key_for, sample_message
from tests.conftest import REPO
from tests.system.echo_peer import ECHO

pytestmark = pytest.mark.system


@pytest.fixture
def peer(router):
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.system.echo_peer", router, "p1"],
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    bus = ZenohBus.connect(router, wait_s=10)
    try:
        assert wait_until(lambda: bus.alive(keys.alive("echo_peer", "p1"), 0.5), 30), (
            "echo peer did not come up"
        )
        time.sleep(0.3)
        yield bus, proc
    finally:
        bus.close()
        proc.terminate()
        proc.wait(10)


def test_every_message_type_crosses_real_zenoh_and_comes_back_equal(peer):
    bus, proc = peer
    got: dict[str, bytes] = {}
    lock = threading.Lock()

    def on(k, p):
        with lock:
            got[k] = p

    bus.subscribe(f"{ECHO}/**", on)
    time.sleep(0.3)
    rng = np.random.default_rng(7)
    sent = {}
    for i, typ in enumerate(ALL_MESSAGE_TYPES):
        key = f"{key_for(typ, 'r1')}/t{i}"  # one key per type (some types share a key)
        sent[keys.remap(key, keys.ROOT, ECHO)] = msg = sample_message(typ, rng, i)
        bus.publish(key, msg)
    assert wait_until(lambda: len(got) == len(sent), 20), (
        f"missing echoes: {sorted(set(sent) - set(got))}"
    )
    for key, msg in sent.items():
        assert decode(got[key], type(msg), key) == msg
    assert proc.poll() is None


def test_malformed_payloads_do_not_crash_a_subscriber(peer):
    bus, proc = peer
    healths: list[Health] = []
    echoes = []
    bus.subscribe(keys.health("echo_peer", "p1"), lambda k, p: healths.append(decode(p, Health, k)))
    bus.subscribe(f"{ECHO}/**", lambda k, p: echoes.append(decode_any(p, k)))
    time.sleep(0.3)
    rng = np.random.default_rng(1)
    good = sample_message(ALL_MESSAGE_TYPES[0], rng)
    from shared.codec import encode

    valid = encode(good)
    bad = [
        os.urandom(50),
        valid[: len(valid) // 2],
        valid[:-1],
        b"",
        b"\x80",
        bytes(reversed(valid)),
    ]
    for payload in bad:
        bus.publish(keys.scan("r1"), payload)
    bus.publish(keys.scan("r1"), good)
    assert wait_until(lambda: len(echoes) == 1, 10)
    assert echoes[0] == good
    assert wait_until(lambda: healths and sum(healths[-1].decode_errors.values()) == len(bad), 10)
    assert healths[-1].decode_errors == {keys.scan("r1"): len(bad)}
    assert proc.poll() is None
