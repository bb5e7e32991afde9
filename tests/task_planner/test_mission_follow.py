"""``run_mission`` (the follower behind ``liftnav mission`` / ``demo``) against a scripted
planner on InMemoryBus: the timeout counts mission time, so a slow simulator gets its time."""

from __future__ import annotations

import threading
import time

from services.task_planner.mission import run_mission
from shared import keys
from shared.bus import InMemoryBus
from shared.msgs import TaskGoalReply, TaskStatus


def scripted_planner(bus, sim_s_per_wall_s: float, canceled: threading.Event):
    """Accepts the goal, then publishes a running status every 50 ms whose mission clock runs
    ``sim_s_per_wall_s`` times the wall clock, and a canceled one once canceled."""
    stop = threading.Event()

    def loop() -> None:
        t0 = time.monotonic()
        while not stop.is_set():
            elapsed = (time.monotonic() - t0) * sim_s_per_wall_s
            outcome = "canceled" if canceled.is_set() else "running"
            st = TaskStatus(goal_id="g", phase="ride", elapsed_s=elapsed, outcome=outcome)
            bus.publish(keys.task_status("r1"), st)
            time.sleep(0.05)

    def on_cancel(key, data):
        canceled.set()

    handles = [
        bus.serve(keys.task_goal("r1"), lambda k, d: TaskGoalReply(goal_id="g", accepted=True)),
        bus.serve(keys.task_cancel("r1"), on_cancel),
        bus.declare_alive(keys.alive("task_planner", "r1")),
    ]
    threading.Thread(target=loop, daemon=True).start()
    return stop, handles


def follow(sim_s_per_wall_s: float, timeout_s: float) -> tuple[dict, float, bool]:
    net = InMemoryBus.Network()
    bus = InMemoryBus(net)
    canceled = threading.Event()
    stop, handles = scripted_planner(InMemoryBus(net), sim_s_per_wall_s, canceled)
    try:
        t0 = time.monotonic()
        rep = run_mission(bus, "r1", "3:lobby", timeout_s, progress=None, goal_id="g")
        return rep, time.monotonic() - t0, canceled.is_set()
    finally:
        stop.set()
        for h in handles:
            h.close()


def test_the_timeout_counts_mission_time_not_wall_time():
    # mission clock 20x the wall clock: 10 s of mission time pass in 0.5 s of wall time
    rep, wall_s, canceled = follow(20.0, timeout_s=10.0)
    assert canceled and not rep["success"]
    assert rep["last_error"].startswith("mission timed out after 10 s (canceled)")
    assert wall_s < 5.0


def test_a_slow_mission_clock_is_given_its_time_up_to_the_wall_cap():
    # mission clock at a quarter of the wall clock: only the wall cap (3 x 0.6 s) stops it
    rep, wall_s, canceled = follow(0.25, timeout_s=0.6)
    assert canceled and not rep["success"]
    assert 1.8 <= wall_s < 6.0
