"""Live view benchmark: `liftnav view`'s CPU while it serves the full robot to a Foxglove client.

Runs a router (in this process), starts ``liftnav view`` as its own process, publishes the full
robot's traffic at its real rates from this process (scan 20 Hz of 1081 beams, camera 10 Hz of
320x240 JPEG + depth, people 20 Hz, odometry and the sim clock 50 Hz, doors, floor and pressure
20 Hz, nav pose 10 Hz, truths, statuses, Health), and connects a client speaking Foxglove's
WebSocket protocol that subscribes to the channels a Foxglove user watches. Measured over the
window: the view process's CPU (share of one core, from its own CPU times) and the rate of every
channel the client receives. Two runs: ``layout`` (the derived channels the repository's layout
shows plus the task status) and ``all`` (every channel, each key's json mirror included).
Target: ``layout`` at <= 10 % of a core with every stream at its published rate.
"""

from __future__ import annotations

import argparse
import asyncio
import io
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgspec
import numpy as np

from shared import keys
from shared.bus import ZenohBus, run_router
from shared.codec import encode
from shared.foxglove.channels import ROBOTS, SIM_PEOPLE, TF, map_topic, robot_topic
from shared.msgs import (
    Clock,
    DoorState,
    ElevatorTruth,
    FloorState,
    Header,
    Health,
    LaserScan,
    Odometry,
    PeopleTracks,
    PeopleTruth,
    Pose2D,
    PoseEstimate,
    Pressure,
    RGBDFrame,
    RobotTruth,
    TaskStatus,
)
from shared.msgs import Path as NavPath
from shared.sample_traffic import sample_message

R = "r1"
TARGET_CPU = 0.10
REPO = Path(__file__).resolve().parents[2]
LAYOUT_TOPICS = [
    TF,
    map_topic("3"),
    robot_topic(R, "scan"),
    robot_topic(R, "pose"),
    robot_topic(R, "path"),
    robot_topic(R, "people"),
    robot_topic(R, "elevators"),
    robot_topic(R, "camera/image"),
    robot_topic(R, "log"),
    ROBOTS,
    SIM_PEOPLE,
    keys.task_status(R),
]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--window-s", type=float, default=20.0, help="measuring window of each run (default 20)"
    )
    p.add_argument(
        "--warmup-s", type=float, default=5.0, help="traffic before each window (default 5)"
    )
    p.add_argument(
        "--runs",
        nargs="+",
        choices=["layout", "all", "idle"],
        default=["layout", "all"],
        help="which subscriptions to measure (idle: no client)",
    )


def _log(msg: str) -> None:
    print(f"bench view: {msg}", file=sys.stderr, flush=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _camera(rng: np.random.Generator) -> RGBDFrame:
    """A 320x240 frame as the simulator's camera makes them (JPEG colour, uint16 depth)."""
    from PIL import Image

    y, x = np.mgrid[0:240, 0:320]
    img = np.stack([(x * 0.8) % 256, (y * 1.1) % 256, ((x + y) * 0.5) % 256], axis=-1).astype(
        np.uint8
    )
    img = np.clip(img + rng.integers(0, 20, img.shape), 0, 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "JPEG", quality=85)
    depth = (1500 + 500 * np.sin(x / 30.0) + rng.integers(0, 30, x.shape)).astype(np.uint16)
    return RGBDFrame(
        header=Header(0, "camera", R),
        width=320,
        height=240,
        rgb_jpeg=buf.getvalue(),
        depth_mm=depth,
        fx=277.0,
        fy=277.0,
        cx=160.0,
        cy=120.0,
        mount=Pose2D(0.15, 0.0, 0.0),
        mount_height_m=1.1,
    )


def streams(rng: np.random.Generator) -> list[tuple[str, float, object]]:
    """(key, rate [Hz], template message) of the full robot, as a demo's log shows them."""
    s = lambda t: sample_message(t, rng, 1, R)  # noqa: E731
    people = PeopleTracks(
        header=Header(0, "3/map", R),
        floor_id="3",
        tracks=[
            msgspec.structs.replace(tr, id=j) for j, tr in enumerate(s(PeopleTracks).tracks * 3)
        ][:6],
    )
    out = [
        (keys.scan(R), 20.0, s(LaserScan)),
        (keys.rgbd(R), 10.0, _camera(rng)),
        (keys.people(R), 20.0, people),
        (keys.odom(R), 50.0, s(Odometry)),
        (keys.sim_clock(), 50.0, Clock(header=Header(0, "sim", ""))),
        (keys.elevator_door(R), 20.0, s(DoorState)),
        (keys.elevator_floor(R), 20.0, s(FloorState)),
        (keys.pressure(R), 20.0, s(Pressure)),
        (keys.nav_pose(R), 10.0, s(PoseEstimate)),
        (keys.truth_robot(R), 10.0, s(RobotTruth)),
        (keys.truth_people(), 10.0, s(PeopleTruth)),
        (
            keys.truth_elevator("east"),
            10.0,
            msgspec.structs.replace(s(ElevatorTruth), elevator_id="east"),
        ),
        (
            keys.truth_elevator("south"),
            10.0,
            msgspec.structs.replace(s(ElevatorTruth), elevator_id="south"),
        ),
        (keys.task_status(R), 2.0, s(TaskStatus)),
        (keys.nav_path(R), 2.0, s(NavPath)),
    ]
    out += [
        (keys.health(svc, R), 1.0, msgspec.structs.replace(s(Health), service=svc))
        for svc in (
            "hw_bridge",
            "nav",
            "people_tracker",
            "elevator_monitor",
            "task_planner",
            "recorder",
            "map_mux",
        )
    ]
    return out


class Publisher(threading.Thread):
    """Publishes every stream at its rate, restamped with a sim clock that starts at 08:00."""

    def __init__(self, bus: ZenohBus, rng: np.random.Generator) -> None:
        super().__init__(name="bench-publisher", daemon=True)
        self.bus, self.streams = bus, streams(rng)
        self.stop = threading.Event()
        self.sent: dict[str, int] = {k: 0 for k, _, _ in self.streams}

    def run(self) -> None:
        t0 = time.monotonic()
        next_t = [t0] * len(self.streams)
        sim0 = 28_800 * 10**9
        while not self.stop.is_set():
            now = time.monotonic()
            for i, (key, hz, msg) in enumerate(self.streams):
                if now >= next_t[i]:
                    stamp = sim0 + int((now - t0) * 1e9)
                    h = msgspec.structs.replace(msg.header, stamp_ns=stamp)
                    self.bus.publish(
                        key, encode(msgspec.structs.replace(msg, header=h)), drop_ok=True
                    )
                    self.sent[key] += 1
                    next_t[i] += 1.0 / hz
            self.stop.wait(max(0.0, min(next_t) - time.monotonic()))


def _cpu_s(pid: int) -> float:
    import psutil

    t = psutil.Process(pid).cpu_times()
    return t.user + t.system


def _watch(url: str, topics: list[str] | None, warmup_s: float, window_s: float, pid: int) -> dict:
    """Connect, subscribe, warm up, then count messages and the view's CPU over the window."""

    from shared.foxglove.wsclient import FoxgloveClient

    async def main() -> dict:
        async with FoxgloveClient(url) as c:
            end_warm = time.monotonic() + warmup_s
            while time.monotonic() < end_warm:  # subscribe as channels appear
                await c.pump(0.5)
                if topics != []:
                    await c.subscribe(topics)
            before = dict(c.got.counts)
            cpu0, t0 = _cpu_s(pid), time.monotonic()
            await c.pump(window_s)
            cpu1, t1 = _cpu_s(pid), time.monotonic()
            span = t1 - t0
            rates = {
                t: round((n - before.get(t, 0)) / span, 2) for t, n in sorted(c.got.counts.items())
            }
            return {
                "cpu_fraction": round((cpu1 - cpu0) / span, 4),
                "window_s": round(span, 1),
                "subscribed": len(c._subs),
                "received_hz": rates,
            }

    return asyncio.run(main())


def run(args: argparse.Namespace) -> dict:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    stop_router = threading.Event()
    threading.Thread(target=run_router, args=(endpoint, stop_router), daemon=True).start()
    port = _free_port()
    err = tempfile.TemporaryFile("w+")
    view = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "view",
            "--endpoint",
            endpoint,
            "--port",
            str(port),
            "--no-goals",
            "--building",
            str(REPO / "data" / "gdc" / "building.yaml"),
        ],
        cwd=REPO,
        stderr=err,
        text=True,
    )
    bus = ZenohBus.connect(endpoint, wait_s=30, name="bench-view")
    pub = Publisher(bus, np.random.default_rng(0))
    try:
        _wait_port(port, view, err, 180.0)
        _log(f"view on ws://127.0.0.1:{port}, publishing the full robot")
        pub.start()
        result: dict = {
            "target_cpu_fraction": TARGET_CPU,
            "published_hz": {k: hz for k, hz, _ in pub.streams},
        }
        for name in args.runs:
            topics = {"layout": LAYOUT_TOPICS, "all": None, "idle": []}[name]
            if name == "idle":
                time.sleep(args.warmup_s)
                cpu0, t0 = _cpu_s(view.pid), time.monotonic()
                time.sleep(args.window_s)
                result[name] = {
                    "cpu_fraction": round((_cpu_s(view.pid) - cpu0) / (time.monotonic() - t0), 4)
                }
            else:
                result[name] = _watch(
                    f"ws://127.0.0.1:{port}", topics, args.warmup_s, args.window_s, view.pid
                )
            _log(f"{name}: {result[name]['cpu_fraction'] * 100:.1f} % of a core")
        lay = result.get("layout")
        if lay:
            rates = lay["received_hz"]
            result["layout_streams_at_rate"] = all(
                rates.get(t, 0) >= 0.9 * hz
                for t, hz in (
                    (robot_topic(R, "scan"), 20.0),
                    (robot_topic(R, "camera/image"), 10.0),
                    (robot_topic(R, "people"), 20.0),
                )
            )
            result["meets_target"] = (
                lay["cpu_fraction"] <= TARGET_CPU and result["layout_streams_at_rate"]
            )
        result["load_avg_1m"] = round(os.getloadavg()[0], 2)
        result["cores"] = os.cpu_count()
        return result
    finally:
        pub.stop.set()
        view.terminate()
        try:
            view.wait(10)
        except subprocess.TimeoutExpired:
            view.kill()
        bus.close()
        stop_router.set()


def _wait_port(port: int, proc: subprocess.Popen, err, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc.poll() is not None:
            err.seek(0)
            raise RuntimeError(f"liftnav view exited: {err.read()[-500:]}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise RuntimeError(f"liftnav view did not listen on {port} within {timeout_s:.0f} s")
