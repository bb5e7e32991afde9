"""How the task planner takes what nav says about its goal: a leg done, a leg failed (routed by
the state it failed in: another riding spot, back out, ride on, try the leg again later), a
goal nav dropped for a lapsed lease (sent again), a goal nav no longer knows (resent)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from msgspec import structs

from services.task_planner.core_mission import SendNavGoal
from shared.msgs import NavGoal
from shared.msgs.nav import LEASE_EXPIRED

if TYPE_CHECKING:
    from services.task_planner.core_planner import TaskPlanner

MAX_SPOT_TRIES = 3  # riding spots tried per boarding when nav finds no way to one
EXIT_RETRY_S = (
    1.5  # pause before trying another way out of the car (people waiting there move aside)
)
# pause before resending a failed leg, times the leg's failures (people in a corridor walk on)
NAV_RETRY_S = 2.0


def check_nav(p: TaskPlanner) -> None:
    """The planner's nav goal against nav's latest status (each tick)."""
    goal, nav = p._nav_goal, p.obs.nav
    if goal is None:
        return
    if nav is not None and nav.goal_id == goal.goal_id:
        p._nav_mismatch_since = None
        if nav.state == "succeeded":
            p._nav_goal = None
            if (
                p.chart.enter.entering.is_active
                and not p.car.past_door_line(p.mission, p.config.min_car_depth_m)
                and p.mission.entries < 3 * p.config.max_entry_attempts
            ):
                # stopped within tolerance but in the light curtain: the door would never close
                depth = p.car.door_depth(p.mission) or 0.0
                p.last_error = f"stopped {depth:.2f} m past the door line: moving deeper"
                p._navigate_into_car()
                return
            p.mission.leg_failures = 0
            if not p.chart.ride.riding.is_active:  # riding: the turn to face the door is done
                p.chart.send("nav_ok")
        elif nav.state == "canceled" and nav.reason.startswith(LEASE_EXPIRED):
            resend_lapsed(p, goal, nav.reason)
        elif nav.state in ("failed", "canceled"):
            nav_failed(p, f"navigation {nav.state}: {nav.reason}")
        return
    # nav reports nothing about our goal (restarted, or a lost reply): resend it after a while
    if p._nav_mismatch_since is None:
        p._nav_mismatch_since = p._now_ns
    elif p._elapsed(p._nav_mismatch_since) > p.config.nav_lost_s:
        p._nav_mismatch_since = None
        p._emit(SendNavGoal(goal))


def resend_lapsed(p: TaskPlanner, goal: NavGoal, reason: str) -> None:
    """nav dropped our goal because our status did not reach it in time (both stalled on a
    busy machine): this planner is alive and the leg is not at fault, so the same goal goes
    again at once, under a new id, counting no try."""
    assert p.mission is not None
    p.mission.nav_failures += 1
    p.last_error = f"navigation canceled: {reason}: sent again"
    p._nav_seq += 1
    p._nav_goal = structs.replace(goal, goal_id=f"{p.mission.goal.goal_id}/{p._nav_seq}")
    p._nav_sent_ns = p._now_ns
    p._nav_mismatch_since = None
    p._emit(SendNavGoal(p._nav_goal))


def nav_failed(p: TaskPlanner, reason: str) -> None:
    assert p.mission is not None
    p._nav_goal = None
    p.mission.nav_failures += 1
    p.last_error = reason
    if p.chart.ride.making_room.is_active:
        p.chart.send("room_made")  # no way there: ride where it is, stepping out later if need be
        return
    if p.chart.ride.stepping_out.is_active:
        p.chart.send("step_out_failed")  # people in front of the door: ride on
        return
    if p.chart.ride.is_active:
        # turning to face the door (the floor changed under it): the ride watch turns again
        # when the car next stands, the monitor decides the rest
        return
    if p.chart.safe_stop.is_active:
        p.chart.send("nav_lost")
    elif p.chart.enter.backing_out.is_active:
        # nav cannot back out (the door closed): in the car we ride, else we call again
        p.chart.send("boarded" if p.car.inside_car(p.mission) else "backout_failed")
    elif p.chart.enter.entering.is_active:
        if "no path" in reason and len(p.mission.bad_spots) < MAX_SPOT_TRIES - 1:
            p.mission.bad_spots.append(
                p.mission.car_spot or p.car.car_pose(p.mission)
            )  # cut off (by a rider): try another
            p.mission.car_spot = p.car.free_spot(p.mission)
            if p.mission.car_spot is not None:
                p._navigate_into_car()
                return
        if "no path" in reason:
            p.mission.car_blocked = (
                True  # no way to any spot (a rider in the way): wait for the next car
            )
        p.chart.send("nav_failed")  # back out
    elif p.chart.go_to_destination.exiting.is_active:
        if (
            p.mission.exit_tries < len(p.car.exit_poses(p.mission)) - 1
            and p.car.door(p.mission) == "open"
        ):
            p.mission.exit_tries += 1  # people in front of the door: try beside it in a moment
            p._exit_retry_ns = p._now_ns + int(EXIT_RETRY_S * 1e9)
            return
        p.chart.send("exit_failed")  # still in the car: ride on and try again
    else:  # an ordinary leg: try again in a moment (a rejection right after the last is likely)
        p.mission.leg_failures += 1
        if p.mission.leg_failures > p.config.nav_retries:
            p._give_up(f"{reason} (after {p.mission.leg_failures} tries)")
            return
        p._nav_retry_ns = p._now_ns + int(NAV_RETRY_S * p.mission.leg_failures * 1e9)
