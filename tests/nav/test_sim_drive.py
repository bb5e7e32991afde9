"""nav's controller driving the in-process simulator (hw_bridge World) on sim time: a short goal
along a GDC corridor, and (slow) entering the east elevator through its open door."""

from __future__ import annotations

import math

import pytest

from services.hw_bridge.core_world import World
from services.nav.bench.harness import NavSim
from services.nav.config import NavConfig
from shared.config import load_config
from shared.msgs import NavGoal
from tests.conftest import REPO

CONFIG = REPO / "deploy" / "params" / "nav.yaml"


def make(gdc_building, tmp_path, start: str) -> NavSim:
    sim = tmp_path / "sim.yaml"
    sim.write_text(
        "seed: 2\npeople: {per_floor: 0}\n"
        "elevators: {dwell_s: 120.0, nudge_after_s: 200.0, start_floor: '3'}\n"
        f"robot: {{start: '{start}'}}\n"
    )
    world = World.from_files(gdc_building, sim, robot="r1")
    ns = NavSim(world, load_config(NavConfig, CONFIG))
    ns.start()
    return ns


def test_short_corridor_goal_reached_without_collision(gdc_building, tmp_path):
    ns = make(gdc_building, tmp_path, "3:200")
    reply, state, reason = ns.goto(-2.6, -4.6, 0.0, timeout_s=40.0)
    assert reply.accepted and state == "succeeded", reason
    _, (x, y, yaw) = ns.truth()
    assert math.hypot(x + 2.6, y + 4.6) < 0.35
    assert ns.collisions() == 0
    assert max(ns.stats.pose_err_m) < 0.2
    assert ns.ctrl.status().state == "succeeded" and ns.ctrl.status().progress == 1.0


@pytest.mark.slow
def test_enter_elevator_through_the_open_door_and_face_it(gdc_building, tmp_path):
    ns = make(gdc_building, tmp_path, "3:elevator_east_front")
    w = ns.world
    w.press_hall("east", "3", 1)
    for _ in range(400):
        ns.run_for(0.1, until_done=False)
        if w.truth_elevator("east").door_opening > 0.95:
            break
    assert w.truth_elevator("east").door_opening > 0.95
    ns.run_for(0.2, until_done=False)  # the door state reaches the static layer
    reply, state, reason = ns.goto(
        -4.775, -2.15, 0.0, timeout_s=90.0, mode="enter_elevator", tolerance_m=0.3
    )
    assert reply.accepted, reply.reason
    assert state == "succeeded", reason
    t = w.truth_robot("r1")
    assert t.in_elevator == "east"
    assert abs(math.remainder(t.pose.yaw + math.pi / 2, 2 * math.pi)) < 0.4  # facing the door (-y)
    assert t.collision_count == 0


def test_relocalize_recovery_pulls_a_pose_off_along_the_corridor_back(gdc_building, tmp_path):
    """GDC bench: AMCL 0.2 m off along a floor-3 corridor put the map's wall inside the footprint;
    the safety stop froze the robot, and a robot standing still never updates AMCL. The first
    recovery re-spreads the particles and settles them on the scans without moving."""
    import numpy as np

    ns = make(
        gdc_building, tmp_path, "3:-6.51,-4.78,-2.93"
    )  # where it froze (a door frame in view)
    ns.run_for(1.0, until_done=False, measure=False)
    _, (x, y, yaw) = ns.truth()
    ns.ctrl.amcl.initialize(
        (x - 0.2, y + 0.09, yaw - 0.08), np.diag([0.02**2, 0.02**2, 0.01**2])
    )  # confidently wrong
    reply = ns.ctrl.handle_goal(
        NavGoal(goal_id="g", floor_id="3", x=x - 6.0, y=y, yaw=math.pi, mode="normal"),
        ns.world.stamp_ns,
    )
    assert reply.accepted, reply.reason
    assert (
        ns.ctrl._begin_recovery(ns.world.stamp_ns, ns.ctrl.pose(), "test").phase
        == "recovery:relocalize"
    )
    ns.run_for(3.0, until_done=False, measure=False)
    _, (tx, ty, _) = ns.truth()
    assert math.hypot(tx - x, ty - y) < 0.02  # it stood still meanwhile
    ex, ey, _ = ns.ctrl.pose()
    assert math.hypot(ex - x, ey - y) < 0.08
