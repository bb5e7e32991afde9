"""``liftnav bench sim --json``: scan_raycast_ms (one 1081-beam scan on a GDC floor at 5 cm),
camera_render_ms (one 320x240 RGBD frame with 5 people in view), sim_cpu_fraction (the whole
simulator loop, 10 people on the robot's floor, lidar + camera + barometer + odometry at real-time
factor 1.0, CPU time per wall second of one core, measured in-process with an InMemoryBus so
encoding and publishing are included). Medians; progress to stderr.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

GDC = Path(__file__).resolve().parents[3] / "data" / "gdc" / "building.yaml"


def add_arguments(parser) -> None:
    parser.add_argument(
        "--building", default=str(GDC), help="building file (default: the GDC floors)"
    )
    parser.add_argument("--floor", default="3")
    parser.add_argument("--scans", type=int, default=200)
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument(
        "--cpu-seconds", type=float, default=10.0, help="wall seconds of the RTF 1.0 run"
    )


def run(args) -> dict:
    from services.hw_bridge.core_sim_camera import camera_available, render_frame
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_config import SimConfig

    out: dict = {}
    print(f"loading {args.building}", file=sys.stderr)
    world = World.from_files(args.building, None, seed=1, robot=None)
    fl = world.floors[args.floor]
    rng = np.random.default_rng(0)
    free = np.argwhere((fl.map.grid == 0) & ~fl.blocked)
    ang = world.lidar.rel_angles
    ts = []
    for _ in range(args.scans):
        x, y = fl.map.cell_to_world(free[rng.integers(len(free))])
        t0 = time.perf_counter()
        fl.caster.cast(
            float(x), float(y), ang + rng.uniform(-math.pi, math.pi), world.cfg.lidar.max_range_m
        )
        ts.append(time.perf_counter() - t0)
    out["scan_raycast_ms"] = round(float(np.median(ts)) * 1e3, 3)
    out["scan_raycast_p90_ms"] = round(float(np.percentile(ts, 90)) * 1e3, 3)
    print(f"scan_raycast_ms {out['scan_raycast_ms']}", file=sys.stderr)

    if camera_available():
        from services.hw_bridge import camera as cam
        from services.hw_bridge.core_sim_camera import figures

        loc = next(iter(world.building.floor(args.floor).locations.values()))
        world.add_robot("bench", pose=(args.floor, *loc))
        st = world.robot_state("bench")
        # five people 2-5 m ahead, spread across the view
        world.crowd.people.clear()
        world.crowd.spawn({args.floor: 5}, rng)
        for i, p in enumerate(world.crowd.people):
            d, lat = 2.0 + 0.7 * i, (i - 2) * 0.5
            p.x = st.x + d * math.cos(st.yaw) - lat * math.sin(st.yaw)
            p.y = st.y + d * math.sin(st.yaw) + lat * math.cos(st.yaw)
            p.state, p.timer_s = "pause", 1e9
        render_frame(world, "bench")  # builds the scene once
        model = world._camera.model
        scene = world._camera.scene(world, args.floor)
        figs = figures(world, args.floor)
        segs = world.door_segments(args.floor)
        ts = []
        for _ in range(args.frames):
            t0 = time.perf_counter()
            cam.render_rgbd(scene, (st.x, st.y, st.yaw), figs, segs, model, rng)
            ts.append(time.perf_counter() - t0)
        out["camera_render_ms"] = round(float(np.median(ts)) * 1e3, 3)
        out["camera_people_in_view"] = len(figs)
        print(f"camera_render_ms {out['camera_render_ms']}", file=sys.stderr)
    else:
        out["camera_render_ms"] = None
        out["camera_note"] = "services.hw_bridge.camera not present"

    out.update(_cpu_fraction(args, SimConfig))
    out["targets"] = {"scan_raycast_ms": 2.0, "camera_render_ms": 15.0, "sim_cpu_fraction": 0.35}
    return out


def _cpu_fraction(args, SimConfig) -> dict:
    from dataclasses import replace

    from services.hw_bridge.config import HwBridgeConfig
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_node import SimNode
    from shared.bus import InMemoryBus
    from shared.node import run_periodic

    cfg = SimConfig()
    cfg = replace(
        cfg,
        people=replace(cfg.people, per_floor=2, on_robot_floor=10),
        robot=replace(
            cfg.robot,
            start=f"{args.floor}:" + next(iter(_building(args).floor(args.floor).locations)),
        ),
    )
    world = World(_building(args), cfg, np.random.default_rng(1))
    world.add_robot("r1", cfg.robot.start)
    world.spawn_people()
    bus = InMemoryBus()
    counts: dict[str, int] = {}
    bus.subscribe("liftnav/**", lambda k, p: counts.__setitem__(k, counts.get(k, 0) + 1))
    node = SimNode(bus, world, "r1", HwBridgeConfig(real_time_factor=1.0))
    for _ in range(50):  # warm up: camera scene, route planners
        node.step_once()
    counts.clear()
    stop = threading.Event()
    timer = threading.Timer(args.cpu_seconds, stop.set)
    print(f"running the simulator at RTF 1.0 for {args.cpu_seconds} s", file=sys.stderr)
    c0, w0, s0 = time.process_time(), time.monotonic(), world.t_s
    timer.start()
    node.activate()
    run_periodic(0.01, node.tick, stop)
    c1, w1, s1 = time.process_time(), time.monotonic(), world.t_s
    node.close()
    on_floor = sum(1 for p in world.crowd.people if p.floor_id == world.robot_state("r1").floor_id)
    return {
        "sim_cpu_fraction": round((c1 - c0) / (w1 - w0), 3),
        "sim_rtf_achieved": round((s1 - s0) / (w1 - w0), 3),
        "people_on_robot_floor": on_floor,
        "messages_per_s": {
            k.rsplit("/", 2)[-2] + "/" + k.rsplit("/", 1)[-1]: round(v / (w1 - w0), 1)
            for k, v in counts.items()
            if "sensor" in k
        },
    }


_B: dict = {}


def _building(args):
    from shared.building import load_building

    if args.building not in _B:
        _B[args.building] = load_building(args.building)
    return _B[args.building]
