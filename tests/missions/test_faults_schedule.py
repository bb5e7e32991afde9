"""The fault bench's schedule: every program and every phase hit over the runs, and ``--only``
makes the chosen runs exactly as the whole bench would (victim, phase, delay), so one run of a
bench can be made again."""

from __future__ import annotations

import argparse

import pytest

from missions.faults import PHASES, VICTIMS, add_arguments, planned_runs


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(list(argv))


def test_the_whole_schedule_hits_every_program_and_phase():
    runs = planned_runs(_args("--runs", "16"))
    assert [r[1] for r in runs] == list(range(300, 316))
    assert {r[2] for r in runs} == set(VICTIMS)
    assert {r[3] for r in runs} == set(PHASES)
    assert all(0.0 <= r[4] <= 6.0 for r in runs)


def test_only_makes_the_named_runs_as_the_whole_bench_does():
    whole = {r[1]: r for r in planned_runs(_args("--runs", "16", "--seed", "300"))}
    some = planned_runs(_args("--runs", "16", "--seed", "300", "--only", "313,302"))
    assert [r[1] for r in some] == [302, 313]
    assert all(r == whole[r[1]] for r in some)


def test_only_rejects_what_is_not_a_seed_list(capsys):
    with pytest.raises(SystemExit) as exc:
        _args("--only", "3x0")
    assert exc.value.code == 2
    assert "seeds like 302,305" in capsys.readouterr().err
