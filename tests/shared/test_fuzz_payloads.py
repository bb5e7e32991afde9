"""The fuzz payload generator: every kind is produced for every message type, bombs are small on
the wire and are refused by decode, and the targets cover what the services read."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from shared import keys
from shared.codec import DecodeError, decode
from shared.fuzz_payloads import INPUTS, KINDS, BadPayloads, inputs, zlib_zeros
from shared.msgs import ALL_MESSAGE_TYPES


@pytest.mark.parametrize("n", [0, 7, 1 << 20, 3 * (1 << 20) + 5])
def test_zlib_zeros_is_a_valid_stream_of_n_zero_bytes(n):
    assert zlib.decompress(zlib_zeros(n)) == bytes(n)


def test_the_issue_bomb_is_under_400_kb():
    assert len(zlib_zeros(400_000_000)) < 400_000


@pytest.mark.parametrize("typ", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_every_kind_for_every_type(typ):
    gen = BadPayloads(np.random.default_rng(0))
    for kind in KINDS:
        for _ in range(5):
            p = gen.payload(typ, kind)
            assert isinstance(p, bytes)
            if kind in ("bomb", "wrong_type", "random_bytes"):
                with pytest.raises(DecodeError):
                    decode(p, typ)


def test_inputs_cover_every_service_and_fill_the_ids():
    targets = inputs("r7", "b", ["e1", "e2"])
    got = {t.key for t in targets}
    assert (
        keys.scan("r7") in got and keys.elevator_call("b", "e2") in got and keys.sim_clock() in got
    )
    assert {t.key for t in targets if t.query} == {
        keys.nav_goal("r7"),
        keys.task_goal("r7"),
        keys.task_cancel("r7"),
    }
    assert set(INPUTS) >= {
        "hw_bridge",
        "elevator_monitor",
        "map_mux",
        "people_tracker",
        "nav",
        "task_planner",
    }


def test_cases_are_reproducible_from_the_seed():
    t = inputs("r1", "gdc", ["east"])
    a = [
        (c.target.key, c.kind, c.payload)
        for c in BadPayloads(np.random.default_rng(5)).cases(t, 50)
    ]
    b = [
        (c.target.key, c.kind, c.payload)
        for c in BadPayloads(np.random.default_rng(5)).cases(t, 50)
    ]
    assert a == b and {k for _, k, _ in a} == set(KINDS)
