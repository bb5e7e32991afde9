"""A short recorded log of elevator_monitor for the rerun tests: the monitor's own node, built
from the same flags a deployment gives it, runs on an InMemoryBus over a scripted scene while a
recorder-like subscriber writes every message (inputs, clock, outputs, Health) to MCAP with a
log time, and a supervisord.conf beside the log holds the command line, as `liftnav up` leaves.

The scene (10 Hz scans, poses and pressure, the planner's status once a second), robot 1 m in
front of the east car's closed door on GDC floor 2:

- 0 .. 2 s   the door is closed and nothing is in the way;
- 2 .. 4 s   a person stands 0.6 m ahead, hiding 40 % of the door's rays (with the default
             ``door.max_occluded_fraction`` 0.3 the monitor says unknown; with 0.5, closed);
- 4 .. 6 s   the door is open.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.codec import peek_type
from shared.mcaplog import McapLogWriter
from shared.msgs import Clock, Header, LaserScan, Pose2D, PoseEstimate, Pressure, TaskStatus
from tests.conftest import GDC_BUILDING

N = 1081
AMIN = -0.75 * math.pi
INC = 1.5 * math.pi / (N - 1)
LOG_T0_NS = 1_700_000_000_000_000_000  # the recorder's wall clock
SIM_T0_NS = 5_000_000_000  # the simulator's clock (what stamps carry)
STEP_NS = 100_000_000
OCCLUDED_FROM_S, OPEN_FROM_S, END_S = 2.0, 4.0, 6.0


def scan(stamp_ns: int, t_s: float, half_door_m: float) -> LaserScan:
    """The wall (and the door in it) 1 m ahead; the door open after OPEN_FROM_S; a person's body
    0.6 m ahead over the door's right 40 % between OCCLUDED_FROM_S and OPEN_FROM_S."""
    a = AMIN + INC * np.arange(N)
    ahead = np.cos(a) > 0.05
    lateral = np.tan(np.where(ahead, a, 0.0))  # where a ray meets the door line, along it [m]
    r = np.where(ahead, 1.0 / np.maximum(np.cos(a), 1e-3), np.inf)
    on_door = ahead & (np.abs(lateral) < half_door_m)
    if t_s >= OPEN_FROM_S:
        r = np.where(on_door, 3.0 / np.maximum(np.cos(a), 1e-3), r)
    elif t_s >= OCCLUDED_FROM_S:
        person = on_door & (lateral < -half_door_m + 0.8 * half_door_m)
        r = np.where(person, 0.6 / np.maximum(np.cos(a), 1e-3), r)
    return LaserScan(
        header=Header(stamp_ns, "laser", "r1"),
        angle_min=AMIN,
        angle_increment=INC,
        range_min=0.05,
        range_max=30.0,
        ranges=r.astype(np.float32),
    )


def monitor_argv(building: Path = GDC_BUILDING) -> list[str]:
    return [
        "--config",
        "deploy/params/elevator_monitor.yaml",
        "--robot",
        "r1",
        "--building",
        str(building),
        "--initial-floor",
        "2",
    ]


def write_supervisord_conf(run_dir: Path, argv: list[str]) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    conf = run_dir / "supervisord.conf"
    conf.write_text(
        "[program:elevator_monitor_r1]\n"
        f"command=python -m services.elevator_monitor {' '.join(argv)} --endpoint tcp/127.0.0.1:9 "
        "--use-sim-time\ndirectory=.\n"
    )
    return conf


def record_monitor_log(out: Path) -> Path:
    """Run the scene through elevator_monitor and write ``out/log/monitor.mcap`` (and
    ``out/run/supervisord.conf``); returns the log's folder."""
    import threading

    from services.elevator_monitor.spec import SPEC
    from shared.service import configure, load_object, make_context

    argv = monitor_argv()
    write_supervisord_conf(out / "run", argv)
    b = load_building(GDC_BUILDING)
    door = b.elevators["east"].stops["2"]
    half = math.dist(door.left, door.right) / 2
    net = InMemoryBus.Network()
    recorder, source = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(0)
    writer = McapLogWriter(out / "log" / "monitor.mcap")
    now = {"log": LOG_T0_NS}

    def record(key: str, payload: bytes) -> None:
        now["log"] += 1000  # one microsecond apart, in the order they arrive
        writer.write(key, payload, now["log"], 0, peek_type(payload))

    recorder.subscribe(keys.all_keys(), record)
    args, cfg, building = configure(SPEC, argv)
    node = load_object(SPEC.build)(
        make_context(SPEC, args, cfg, building, InMemoryBus(net), clock, threading.Event())
    )
    node.activate()
    pose = Pose2D(door.center[0], door.center[1] - 1.0, math.pi / 2)
    rng = np.random.default_rng(3)
    for k in range(int(END_S * 1e9 / STEP_NS)):
        t_s, stamp = k * STEP_NS / 1e9, SIM_T0_NS + k * STEP_NS
        now["log"] = LOG_T0_NS + k * STEP_NS
        clock.set(stamp)
        source.publish(keys.sim_clock(), Clock(header=Header(stamp)))
        if k % 10 == 0:
            source.publish(
                keys.task_status("r1"),
                TaskStatus(
                    header=Header(stamp, "", "r1"),
                    phase="wait_car",
                    floor_id="2",
                    elevator_id="east",
                ),
            )
        source.publish(
            keys.nav_pose("r1"),
            PoseEstimate(header=Header(stamp, "2/map", "r1"), floor_id="2", pose=pose),
        )
        if k > 0:  # the first scan a step after the first pose: over zenoh it could overtake it
            source.publish(keys.scan("r1"), scan(stamp, t_s, half))
        source.publish(
            keys.pressure("r1"),
            Pressure(
                header=Header(stamp, "", "r1"), pressure_pa=100500.0 + float(rng.normal(0, 1.0))
            ),
        )
        node.tick()
        if k % 10 == 9:
            node.node.tick(force=True)  # Health once a second of the scene, as a live service
    node.close()
    writer.close()
    return out / "log"
