"""What the task planner watches while it rides: arrival at the target floor (the door open,
the floor confirmed), stops at other floors (staying in, making room for a rider behind the
robot, stepping out when held too long), and a ride that takes too long (a re-call)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from shared.msgs import FloorState

if TYPE_CHECKING:
    from services.task_planner.core_planner import TaskPlanner

FACE_RETRY_S = 2.0  # since the last nav goal, before turning to face the door again


def check_ride(p: TaskPlanner, in_state: float) -> None:
    m, fs = p.mission, p.obs.floor
    assert m is not None
    if fs is not None and fs.moving:
        m.arrived_at = ""  # the car moves: the next arrival is a ride
    if held_at_stop(p, fs):
        return
    if (
        fs is not None
        and not fs.moving
        and fs.floor_id
        and p._nav_goal is None
        and p._nav_on(fs.floor_id)
        and p._elapsed(p._nav_sent_ns) > FACE_RETRY_S
    ):
        # a turn to face the door that the car's moving off cut short (nav drops a goal whose
        # floor changes): again while it stands, or the lidar never sees the door open
        p._face_door()
    if (
        fs is not None
        and fs.confirmed
        and fs.floor_id
        and p.car.door(p.mission) == "open"
        and not fs.moving
    ):
        if fs.floor_id == m.target_floor:
            if m.arrived_at != fs.floor_id:  # not a second try to get out at the same stop
                m.rides, m.arrived_at = m.rides + 1, fs.floor_id
            p.chart.send("at_target")
            return
        if fs.floor_id != p._last_stop_floor:
            m.wrong_floor_stops += 1
            p._last_stop_floor = fs.floor_id
            p.last_error = f"car stopped at floor {fs.floor_id}, not {m.target_floor}: staying in"
    if in_state > p.config.ride_timeout_s:
        p._recall_or_give_up(f"floor {m.target_floor} not reached")


def held_at_stop(p: TaskPlanner, fs: FloorState | None) -> bool:
    """Riding, the car stands at a floor that is not ours with its door open: after
    ``make_room_after_s`` with riders behind the robot it moves out of their way; after
    ``ask_again_held_s`` it asks for its floor again (nobody may have pressed it); after
    ``stuck_in_car_s`` (not where it boarded) it gets out and calls a car again."""
    m, cfg = p.mission, p.config
    stopped = (
        fs is not None
        and not fs.moving
        and fs.confirmed
        and bool(fs.floor_id)
        and fs.floor_id != m.target_floor
    )
    if not stopped or p.car.door(m) != "open":
        if fs is None or fs.moving:
            m.stop_open_since_ns, m.made_room, m.asked_at_stop = None, False, False
        return False
    if m.stop_open_since_ns is None:
        m.stop_open_since_ns = p._now_ns
    held_s = p._elapsed(m.stop_open_since_ns)
    if held_s > cfg.stuck_in_car_s and fs.floor_id != m.boarded_at and p._nav_goal is None:
        p.last_error = (
            f"held {held_s:.0f} s at floor {fs.floor_id} with the door open: "
            "stepping out to call again"
        )
        p.chart.send("step_out")
        return True
    if held_s > cfg.ask_again_held_s and not m.asked_at_stop:
        m.asked_at_stop = True
        p.last_error = (
            f"held {held_s:.0f} s at floor {fs.floor_id}: asking for floor {m.target_floor} again"
        )
        p._ask(
            "press",
            fs.floor_id,
            "",
            m.target_floor,
            f"Could you please press {m.target_floor} for me?",
        )
        return True
    if held_s > cfg.make_room_after_s and not m.made_room and p._nav_goal is None:
        m.made_room = True
        m.room_spot = p.car.spot_making_room(m, fs.floor_id)
        if m.room_spot is not None:
            p.last_error = f"a rider behind the robot at floor {fs.floor_id}: making room"
            p.chart.send("make_room")
            return True
    return False
