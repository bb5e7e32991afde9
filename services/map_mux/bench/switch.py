"""Switch latency of map_mux over real processes: FloorState published by a robot -> that robot
has received and decoded its new floor's map.

A router process and a map_mux process (``python -m services.map_mux``) serve a building of
``n_floors`` floors of 1400 x 1800 cells; ``n_robots`` robots, each its own zenoh session in
this process, publish FloorState at ``floor_rate_hz`` (as their elevator monitors would) and
subscribe to their maps. Each switch changes one robot's floor and times the map's arrival
(decoded: switch_*; bytes only: switch_bytes_p99_ms).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from services.map_mux.bench.tall_building import make_tall_building
from shared import keys
from shared.bus import ZenohBus
from shared.codec import DecodeError, decode
from shared.msgs import FloorState, Header, OccupancyGrid
from shared.net import free_port, wait_port

REPO = Path(__file__).resolve().parents[3]


def start_router(port: int) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "router", "--endpoint", f"tcp/127.0.0.1:{port}"],
        cwd=REPO,
        stderr=subprocess.DEVNULL,
    )
    wait_port(port, 15)
    return p


def start_map_mux(building: Path, endpoint: str, log_path: Path | None = None) -> subprocess.Popen:
    # the open file is handed to the child
    err = open(log_path, "ab") if log_path else subprocess.DEVNULL  # noqa: SIM115
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.map_mux",
            "--config",
            str(REPO / "deploy/params/map_mux.yaml"),
            "--building",
            str(building),
            "--endpoint",
            endpoint,
        ],
        cwd=REPO,
        stderr=err,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def stop(p: subprocess.Popen) -> None:
    p.terminate()
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait(5)


class Robot:
    """One robot's zenoh session: publishes FloorState, receives (and decodes) its map."""

    def __init__(self, name: str, endpoint: str, floor: str) -> None:
        self.name, self.floor = name, floor
        self.bus = ZenohBus.connect(endpoint, wait_s=10)
        # (monotonic arrival after decode, floor, version)
        self.maps: list[tuple[float, str, int]] = []
        self.recv: dict[float, float] = {}  # arrival after decode -> arrival of the bytes
        self.cv = threading.Condition()
        self.bus.subscribe(keys.robot_map(name), self._on_map)

    def _on_map(self, key: str, payload: bytes) -> None:
        t_recv = time.monotonic()
        try:
            m = decode(payload, OccupancyGrid, key)
        except DecodeError:
            return
        with self.cv:
            t = time.monotonic()
            self.maps.append((t, m.floor_id, m.version))
            self.recv[t] = t_recv
            self.cv.notify_all()

    def publish_floor(self) -> None:
        self.bus.publish(
            keys.elevator_floor(self.name),
            FloorState(header=Header(robot=self.name), floor_id=self.floor, confirmed=True),
        )

    def wait_map(self, floor: str, after: float, timeout_s: float) -> float | None:
        end = time.monotonic() + timeout_s
        with self.cv:
            while True:
                for t, f, _ in self.maps:
                    if f == floor and t >= after:
                        return t
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self.cv.wait(left)


def _wait_served(endpoint: str, mux: subprocess.Popen) -> float:
    """Seconds until map_mux answers a query for floor 1's map."""
    probe = ZenohBus.connect(endpoint, wait_s=10)
    t0 = time.monotonic()
    while not probe.query(keys.building_map("tall", "1"), timeout_s=1.0):
        if time.monotonic() - t0 > 60 or mux.poll() is not None:
            raise RuntimeError(
                f"map_mux did not serve within 60 s (exit {mux.poll()}); see its log"
            )
        time.sleep(0.2)
    ready_s = time.monotonic() - t0
    probe.close()
    return ready_s


def _timed_switches(
    robots: list[Robot], floors: list[str], switches: int, rng: np.random.Generator, progress
) -> tuple[list[float], list[float], int]:
    """One robot at a time to another floor: (decoded latencies [ms], bytes-in latencies [ms],
    maps lost)."""
    lat_ms, recv_ms, lost = [], [], 0
    for k in range(switches):
        r = robots[int(rng.integers(len(robots)))]
        r.floor = str(rng.choice([f for f in floors if f != r.floor]))
        t_send = time.monotonic()
        r.publish_floor()
        t = r.wait_map(r.floor, t_send, 2.0)
        if t is None:
            lost += 1
        else:
            lat_ms.append((t - t_send) * 1e3)
            recv_ms.append((r.recv[t] - t_send) * 1e3)
        if (k + 1) % 50 == 0:
            progress(f"{k + 1}/{switches} switches, median {np.median(lat_ms):.1f} ms")
        time.sleep(float(rng.uniform(0.01, 0.05)))
    return lat_ms, recv_ms, lost


def _burst(robots: list[Robot], floors: list[str], rng: np.random.Generator) -> list[float]:
    """Every robot switches at once: each one's latency [ms] (inf: no map)."""
    burst_ms = []
    t_send = time.monotonic()
    for r in robots:
        r.floor = str(rng.choice([f for f in floors if f != r.floor]))
        r.publish_floor()
    for r in robots:
        t = r.wait_map(r.floor, t_send, 3.0)
        burst_ms.append(float("inf") if t is None else (t - t_send) * 1e3)
    return burst_ms


def run_switch_bench(
    gdc_building: Path,
    n_robots: int = 10,
    n_floors: int = 10,
    switches: int = 200,
    floor_rate_hz: float = 10.0,
    seed: int = 0,
    progress=print,
) -> dict:
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="map_mux_bench_") as tmp:
        building = make_tall_building(
            gdc_building, Path(tmp) / "tall", n_floors, (1400, 1800), seed
        )
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        router = start_router(port)
        mux = start_map_mux(building, endpoint, Path(tmp) / "map_mux.log")
        robots: list[Robot] = []
        stop_evt = threading.Event()
        try:
            ready_s = _wait_served(endpoint, mux)
            progress(f"map_mux ready with {n_floors} floors in {ready_s:.1f} s")
            floors = [str(i + 1) for i in range(n_floors)]
            robots = [Robot(f"r{i}", endpoint, floors[i % n_floors]) for i in range(n_robots)]

            def heartbeat() -> None:
                while not stop_evt.wait(1.0 / floor_rate_hz):
                    for r in robots:
                        r.publish_floor()

            hb = threading.Thread(target=heartbeat, daemon=True)
            hb.start()
            for r in robots:  # first map of each robot
                if r.wait_map(r.floor, 0.0, 10.0) is None:
                    raise RuntimeError(f"robot {r.name} got no first map")
            lat_ms, recv_ms, lost = _timed_switches(robots, floors, switches, rng, progress)
            burst_ms = _burst(robots, floors, rng)
        finally:
            stop_evt.set()
            for r in robots:
                r.bus.close()
            stop(mux)
            stop(router)
    lat = np.array(lat_ms) if lat_ms else np.array([float("inf")])
    return {
        "switch_p50_ms": float(np.percentile(lat, 50)),
        "switch_p99_ms": float(np.percentile(lat, 99)),
        "switch_max_ms": float(lat.max()),
        # bytes in, before decode
        "switch_bytes_p99_ms": float(np.percentile(recv_ms, 99)) if recv_ms else float("inf"),
        "switch_lost": lost,
        "switch_count": len(lat_ms),
        "switch_burst_max_ms": float(max(burst_ms)),
        "map_mux_ready_s": ready_s,
        "robots": n_robots,
        "floors": n_floors,
    }
