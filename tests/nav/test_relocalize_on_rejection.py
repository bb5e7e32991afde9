"""A goal refused because the start is walled in re-spreads the pose cloud (bench faults seed
304: a nav restarted from its saved pose settled 15 cm off by an office door, and every goal
was "not connected" until the mission failed); at most once every 10 s, never in a car, and not
for a goal that is itself the problem."""

from __future__ import annotations

import numpy as np

from services.nav.core_global_planner import PlanningError
from services.nav.pose_resets import REJECTION_RELOCALIZE_S
from shared.building import load_building
from shared.msgs import NavGoal
from tests.nav.test_controller_floor import localised

S = 1_000_000_000


def _refusing(nav, reason: str):
    def plan(*a, **k):
        raise PlanningError(reason)

    nav.planner.plan = plan


def _spread(nav) -> float:
    return float(np.std(nav.amcl.poses[:, 0]))


def _goal(i: int) -> NavGoal:
    return NavGoal(goal_id=f"g{i}", floor_id="3", x=-1.0, y=-5.0, yaw=0.0, tolerance_m=0.2)


def test_a_walled_in_start_relocalises_at_most_every_10_s(gdc_building):
    nav = localised(load_building(gdc_building), (-4.775, -5.0, 0.0))
    _refusing(nav, "no path: the goal is not connected to the start through free space")
    tight = _spread(nav)
    rep = nav.handle_goal(_goal(1), 100 * S)
    assert not rep.accepted and "relocalising" in rep.reason
    assert _spread(nav) > 5 * tight  # re-spread about the estimate
    assert nav.amcl.nomotion_updates > 0  # to settle standing still
    again = nav.handle_goal(_goal(2), 105 * S)
    assert not again.accepted and "relocalising" not in again.reason
    later = nav.handle_goal(_goal(3), 100 * S + int((REJECTION_RELOCALIZE_S + 1) * S))
    assert "relocalising" in later.reason


def test_no_relocalising_for_a_bad_goal_or_in_a_car(gdc_building):
    nav = localised(load_building(gdc_building), (-4.775, -5.0, 0.0))
    _refusing(nav, "goal (-1.00, -5.00) is in an obstacle or too close to one")
    tight = _spread(nav)
    assert "relocalising" not in nav.handle_goal(_goal(1), 100 * S).reason
    assert _spread(nav) == tight
    _refusing(nav, "no path: the goal is not connected to the start through free space")
    nav.driver.in_car = True
    assert "relocalising" not in nav.handle_goal(_goal(2), 200 * S).reason
    assert _spread(nav) == tight
