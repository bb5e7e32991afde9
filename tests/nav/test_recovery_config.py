"""Recoveries (progress checker, behaviour order, rotate and back-up ends) and config loading."""

from __future__ import annotations

import math

import pytest

from services.nav.config import NavConfig
from services.nav.core_recovery import (
    BackUp,
    Clearance,
    ProgressMonitor,
    RecoveryParams,
    RecoveryRunner,
    Rotate,
)
from shared.config import ConfigError, load_config
from tests.conftest import REPO

S = 1_000_000_000


def test_progress_monitor_declares_stuck_after_timeout_without_motion():
    m = ProgressMonitor(RecoveryParams(stuck_timeout_s=5.0, stuck_distance_m=0.2))
    assert not m.stuck(0, (0.0, 0.0))
    assert not m.stuck(4 * S, (0.1, 0.0))
    assert m.stuck(5 * S, (0.1, 0.0))
    assert not m.stuck(6 * S, (0.3, 0.0))  # moved: the clock restarts
    assert not m.stuck(10 * S, (0.3, 0.0)) and m.stuck(11 * S, (0.3, 0.0))


def test_runner_tries_behaviours_in_order_then_is_exhausted():
    r = RecoveryRunner(
        RecoveryParams(behaviors=("clear_costmaps", "rotate", "back_up"), max_rounds=1)
    )
    names = [r.begin(0, (0.0, 0.0, 0.0)) for _ in range(3)]
    assert names == ["clear_costmaps", "rotate", "back_up"] and r.exhausted
    r.reset()
    assert not r.exhausted


def test_rotate_turns_its_angle_then_stops():
    rot = Rotate(math.pi / 2, 0.5, 30.0)
    rot.start(0, (0.0, 0.0, 0.0))
    yaw, t = 0.0, 0
    while True:
        v, w, done = rot.step(t, (0.0, 0.0, yaw), Clearance())
        if done:
            break
        assert v == 0.0 and w == 0.5
        yaw += w * 0.1
        t += S // 10
    assert yaw == pytest.approx(math.pi / 2, abs=0.06)


def test_back_up_stops_at_distance_or_when_blocked_behind():
    b = BackUp(0.3, 0.1, 30.0)
    b.start(0, (0.0, 0.0, 0.0))
    assert b.step(0, (0.0, 0.0, 0.0), Clearance()) == (-0.1, 0.0, False)
    assert b.step(S, (-0.31, 0.0, 0.0), Clearance())[2]
    b.start(0, (0.0, 0.0, 0.0))
    assert b.step(0, (0.0, 0.0, 0.0), Clearance(back_m=0.05)) == (0.0, 0.0, True)


def test_deploy_params_load():
    cfg = load_config(NavConfig, REPO / "deploy" / "params" / "nav.yaml")
    assert [s.type for s in cfg.local_costmap.layers] == [
        "static",
        "obstacle",
        "people",
        "inflation",
    ]
    assert cfg.controller.control_rate_hz >= 10 and cfg.planner.algorithm == "dijkstra"


@pytest.mark.parametrize(
    "text, field",
    [
        ("teb: {v_max_mps: fast}", "teb.v_max_mps"),
        ("planner: {nope: 1}", "planner.nope"),
        ("local_costmap: {layers: [{type: lava}]}", "local_costmap.layers[0].type"),
        ("controller: {control_rate_hz: 5.0}", "control_rate_hz"),
        ("local_costmap: {layers: [{type: obstacle}]}", "needs a static layer"),
    ],
)
def test_bad_config_names_the_field(tmp_path, text, field):
    p = tmp_path / "nav.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_config(NavConfig, p)
