"""The guards of the mission's states: ``while_<state>(planner, in_state)`` runs each tick for
every active state, outermost first (``TaskPlanner._check_state``), sends the event the
observations call for and returns True when it did (entry actions are the planner's
``enter_<state>``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from services.task_planner.core_car_view import elevator_id
from services.task_planner.core_mission import CancelNav
from services.task_planner.core_ride_watch import check_ride

if TYPE_CHECKING:
    from services.task_planner.core_planner import TaskPlanner

ENTER_PROGRESS_M = 0.1  # deeper into the car than the best so far by this much: entering goes on


def while_wait_door(p: TaskPlanner, in_state: float) -> bool:
    m = p.mission
    other = p.car.other_open_car(m, p._now_ns)
    if p.car.door(m) == "open" and not p.car.door_closing(m):
        p.chart.send("door_opened")
    elif other is not None:
        p._switch_car(f"elevator {other.id} opened first", to=other)
    elif in_state > p.config.call_timeout_s:
        p._recall_or_give_up("no car came", switch=True)
    else:
        return False
    return True


def while_let_out(p: TaskPlanner, in_state: float) -> bool:
    if p.car.door(p.mission) == "closed":
        p.chart.send("door_closed")
    elif in_state >= p.config.let_out_s and not p.obs.someone_exiting(elevator_id(p.mission)):
        p.chart.send("exit_clear")
    elif in_state > p.config.let_out_max_s:
        p.chart.send("exit_clear")
    else:
        return False
    return True


def while_check_room(p: TaskPlanner, in_state: float) -> bool:
    m, cfg = p.mission, p.config
    shown = p.obs.lantern(m.elevator.id, p._now_ns, cfg.lantern_max_age_s)
    if p.car.door(m) == "closed":
        p.chart.send("door_closed")
    elif shown in ("up", "down") and shown != p._way():
        m.wrong_way_cars += 1
        p.last_error = f"elevator {m.elevator.id} is going {shown}, not {p._way()}: letting it go"
        p.chart.send("no_room")
    elif not m.car_blocked and p.car.has_room(m):
        turn = p.fleet.turn(m, p._now_ns)
        if not turn.board:  # another robot's turn (core_arbitration): wait here, out of the doorway
            p.last_error = f"elevator {m.elevator.id}: {turn.reason}"
            return False
        if m.boardings >= cfg.max_entry_attempts:
            p._give_up(
                f"could not board elevator {m.elevator.id} in {m.boardings} tries: {p.last_error}"
            )
        else:
            p.chart.send("room")
    else:
        p.chart.send("no_room")
    return True


def while_wait_next(p: TaskPlanner, in_state: float) -> bool:
    m = p.mission
    other = p.car.other_open_car(m, p._now_ns)
    if other is not None:
        m.car_blocked = False
        p._switch_car(f"elevator {m.elevator.id} had no room and {other.id} is open", to=other)
    elif p.car.door(m) == "closed" or in_state > p.config.call_timeout_s:
        m.car_blocked = False  # a new visit of the car: look again
        if not p._switch_car(f"elevator {m.elevator.id} had no room"):
            p.chart.send("door_closed")
    else:
        return False
    return True


def _drop_leg(p: TaskPlanner, why: str, cancel: str, event: str) -> None:
    """Cancel the nav goal of the running leg (``cancel`` tells nav why) and send ``event``."""
    p.last_error = why
    p._emit(CancelNav(cancel))
    p._nav_goal = None
    p.chart.send(event)


def while_enter(p: TaskPlanner, in_state: float) -> bool:
    """Entering or backing out, the car leaves with the robot past the door line: it rides
    (never back out at another floor)."""
    if p.obs.floor is None or not p.obs.floor.moving or not p.car.past_door_line(p.mission):
        return False
    _drop_leg(p, "the car left with the robot in it: riding", "the car is moving", "boarded")
    return True


def while_entering(p: TaskPlanner, in_state: float) -> bool:
    # once past the door line the light curtain holds the door: keep going in
    m, cfg = p.mission, p.config
    if p.car.door_closing(m) and not p.car.past_door_line(m):
        _drop_leg(
            p, "door started closing while entering: backing out", "door closing", "door_closing"
        )
    elif entering_stalled(p):  # blocked in the doorway: do not stand on the door line
        why = f"no way into the car for {cfg.enter_timeout_s:g} s: backing out"
        _drop_leg(p, why, "entering took too long", "nav_failed")
    else:
        return False
    return True


def while_backing_out(p: TaskPlanner, in_state: float) -> bool:
    """The door shuts while the robot backs out still inside the car (a nudged door): nav would
    find no way through it, recovery after recovery, while the car stands with nobody's call:
    it rides, and asks for its floor."""
    m = p.mission
    if not p.car.door_closing(m) or not p.car.inside_car(m):
        return False
    why = "the door closed with the robot in the car: riding"
    _drop_leg(p, why, "the car door closed", "boarded")
    return True


def entering_stalled(p: TaskPlanner) -> bool:
    """No progress of ENTER_PROGRESS_M into the car for ``enter_timeout_s``: a robot slowed
    down by late inputs still gets deeper; one blocked in the doorway does not."""
    depth = p.car.door_depth(p.mission)
    if depth is not None and (
        p._enter_best_m is None or depth > p._enter_best_m + ENTER_PROGRESS_M
    ):
        p._enter_best_m, p._enter_progress_ns = depth, p._now_ns
    return p._elapsed(p._enter_progress_ns) > p.config.enter_timeout_s


def while_riding(p: TaskPlanner, in_state: float) -> bool:
    check_ride(p, in_state)
    return True


def _shut_in(p: TaskPlanner, event: str) -> bool:
    """On its way out of the car, the door closes with the robot still inside: nav would only
    find no path through the shut door, recovery after recovery. Its goal is canceled."""
    m = p.mission
    if p._nav_goal is None or not p.car.door_closing(m) or not p.car.inside_car(m):
        return False
    _drop_leg(
        p, "the door closed before the robot was out: riding on", "the car door closed", event
    )
    return True


def while_stepping_out(p: TaskPlanner, in_state: float) -> bool:
    return _shut_in(p, "step_out_failed")  # the car leaves with the robot: it rides


def while_exiting(p: TaskPlanner, in_state: float) -> bool:
    m = p.mission
    if _shut_in(p, "exit_failed"):
        return True
    if p._nav_goal is not None or p._exit_retry_ns is None or p._now_ns < p._exit_retry_ns:
        return False
    p._exit_retry_ns = None
    if p.car.door(m) == "open":
        p._navigate(m.target_floor, p.car.exit_poses(m)[m.exit_tries], "exit_elevator")
    else:
        p.last_error = "door closed before a way out was found: riding on"
        p.chart.send("exit_failed")
    return True


def while_wait_clear(p: TaskPlanner, in_state: float) -> bool:
    if p.car.door(p.mission) == "closed":
        p.last_error = "door closed before the doorway cleared: asking for the floor again"
        p.chart.send("door_closed")
    elif in_state > p.config.exit_wait_max_s or (
        not p.obs.doorway_blocked(elevator_id(p.mission)) and p._nav_on(p.mission.target_floor)
    ):
        p.chart.send("clear")
    else:
        return False
    return True


def while_relocalize(p: TaskPlanner, in_state: float) -> bool:
    pose = p.obs.pose
    if pose is not None and pose.floor_id == p.mission.target_floor and pose.converged:
        p.chart.send("localized")
    elif in_state > p.config.relocalize_timeout_s:
        p.chart.send("timeout")
    else:
        return False
    return True
