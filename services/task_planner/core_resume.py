"""A mission that survives a planner restart: the snapshot written on every transition, and
where a restarted planner re-enters it.

``snapshot(planner)`` is plain JSON (the goal, the state path, the chosen car, the counters, the
sequence numbers of nav goals and help requests). A restarted planner reads it back with
``restore_mission`` and, once it has observed where the robot is (its floor, its pose against
the car's door line, a moving car), ``resume_event`` names the chart event that re-enters the
right state, or the reason the mission cannot go on:

    was in                 the robot now                              re-enters
    go_to_elevator         anywhere on the start floor                navigate_front (choose a car
                                                                      if none yet)
    wait_car               -                                          call (asks again)
    enter                  inside the car, or the car moving          riding
                           on the door line                           entering (goes on in)
                           in the hallway                             call
    ride                   -                                          riding
    go_to_destination      in or at the car                           exiting
                           on the target floor, out of the car        navigate
                           elsewhere, out of any car                  (fails: it cannot tell how
                                                                      it got there)
    safe_stop              -                                          canceled

Entry actions run as on a first entry (a nav goal is sent again, a person asked again).
"""

from __future__ import annotations

from typing import Any

import msgspec

from services.task_planner.core_car_view import CarView
from services.task_planner.core_mission import Mission, Observations
from shared.building import Building
from shared.msgs import TaskGoal

VERSION = 1
_COUNTERS = (
    "recalls",
    "rides",
    "arrived_at",
    "wrong_floor_stops",
    "nav_failures",
    "leg_failures",
    "car_blocked",
    "entries",
    "boardings",
    "exit_tries",
    "phase_ns",
    "ended_ns",
    "wrong_way_cars",
    "boarded_at",
)


def snapshot(planner: Any) -> dict:
    """What a restarted planner needs to go on with the running mission."""
    m: Mission = planner.mission
    return {
        "version": VERSION,
        "robot": planner.robot,
        "building": planner.building.name,
        "outcome": planner.outcome,
        "state_path": planner.chart.path(),
        "phase": planner._phase,
        "last_error": planner.last_error,
        "nav_seq": planner._nav_seq,
        "help_seq": planner._help_seq,
        "goal": msgspec.to_builtins(m.goal),
        "mission": {
            "target_floor": m.target_floor,
            "target_pose": list(m.target_pose),
            "start_floor": m.start_floor,
            "accepted_ns": m.accepted_ns,
            "elevator_id": m.elevator.id if m.elevator else "",
            "car_spot": list(m.car_spot) if m.car_spot else None,
            **{k: getattr(m, k) for k in _COUNTERS},
        },
    }


class ResumeError(ValueError):
    """A snapshot that cannot be resumed (another robot's or building's, unknown car or floor)."""


def restore_mission(data: dict, building: Building, robot: str) -> Mission:
    """The Mission of a snapshot, checked against this planner's building and robot."""
    if not isinstance(data, dict) or data.get("version") != VERSION:
        raise ResumeError(f"not a version-{VERSION} mission snapshot")
    if data.get("robot") != robot or data.get("building") != building.name:
        raise ResumeError(
            f"the snapshot is robot {data.get('robot')!r} in {data.get('building')!r}, "
            f"not {robot!r} in {building.name!r}"
        )
    try:
        goal = msgspec.convert(data["goal"], TaskGoal)
        md = data["mission"]
        if md["target_floor"] not in building.floors or md["start_floor"] not in building.floors:
            raise ResumeError(
                f"floors {md['start_floor']!r} -> {md['target_floor']!r} are not in the building"
            )
        eid = md["elevator_id"]
        if eid and eid not in building.elevators:
            raise ResumeError(f"elevator {eid!r} is not in the building")
        m = Mission(
            goal,
            md["target_floor"],
            tuple(md["target_pose"]),
            md["start_floor"],
            int(md["accepted_ns"]),
            elevator=building.elevators[eid] if eid else None,
            car_spot=tuple(md["car_spot"]) if md.get("car_spot") else None,
        )
        for k in _COUNTERS:
            setattr(m, k, md[k])
    except (KeyError, TypeError, ValueError, msgspec.ValidationError) as exc:
        if isinstance(exc, ResumeError):
            raise
        raise ResumeError(f"a broken mission snapshot: {type(exc).__name__}: {exc}") from None
    return m


def resume_event(
    state_path: list[str], m: Mission, obs: Observations, car: CarView
) -> tuple[str, str]:
    """(chart event, "") to re-enter the mission, or ("", why it cannot go on)."""
    root = state_path[0] if state_path else "idle"
    floor = _robot_floor(obs)
    if not floor:
        return "", "cannot resume the mission: the robot's floor is not known"
    moving = obs.floor is not None and obs.floor.moving
    if root == "safe_stop":
        return "resume_canceled", ""
    if root in ("idle", "go_to_elevator"):
        return ("resume_front", "") if m.elevator is not None else ("start_ride", "")
    if root == "wait_car":
        return "resume_call", ""
    if root == "ride":
        return "resume_riding", ""
    if root == "enter":
        if moving or car.inside_car(m):
            return "resume_riding", ""
        return ("resume_entering", "") if car.past_door_line(m) else ("resume_call", "")
    if root == "go_to_destination":
        in_or_at_car = m.elevator is not None and (
            moving or car.past_door_line(m, -car.config.robot_length_m)
        )
        if in_or_at_car:
            return ("resume_exiting", "") if floor == m.target_floor else ("resume_riding", "")
        if floor == m.target_floor:
            return "resume_navigate", ""
        return (
            "",
            f"cannot resume the mission: the robot is on floor {floor}, not {m.target_floor}, "
            "and in no car",
        )
    return "", f"cannot resume the mission from state {'/'.join(state_path)!r}"


def _robot_floor(obs: Observations) -> str:
    if obs.floor is not None and obs.floor.floor_id:
        return obs.floor.floor_id
    return obs.pose.floor_id if obs.pose is not None else ""
