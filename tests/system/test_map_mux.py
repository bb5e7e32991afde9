"""map_mux as a real process over a real router: several robots on different floors, switches,
a late nav's query, a broken floor reported in Health, and a restart while robots run."""

from __future__ import annotations

import threading
import time

import pytest

from services.map_mux.bench.switch import Robot, start_map_mux, stop
from shared import keys
from shared.bus import ZenohBus
from shared.codec import decode
from shared.msgs import Health, OccupancyGrid
from tests.map_mux.helpers import gdc_copy

pytestmark = pytest.mark.system


def _wait_served(endpoint: str, proc, timeout_s: float = 40.0) -> None:
    probe = ZenohBus.connect(endpoint, wait_s=10)
    try:
        end = time.monotonic() + timeout_s
        while not probe.query(keys.building_map("gdc", "2"), timeout_s=1.0):
            assert proc.poll() is None, f"map_mux exited with {proc.returncode}"
            assert time.monotonic() < end, "map_mux did not serve in time"
            time.sleep(0.2)
    finally:
        probe.close()


def test_fleet_switches_late_query_health_and_restart(router, gdc_building, tmp_path):
    (tmp_path / "bad.yaml").write_text("image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    building = gdc_copy(tmp_path, [{"id": "4", "level": 4, "map": str(tmp_path / "bad.yaml")}])
    mux = start_map_mux(building, router, tmp_path / "mux.log")
    robots: list[Robot] = []
    stop_hb = threading.Event()
    watcher = ZenohBus.connect(router, wait_s=10)
    health: list[Health] = []
    watcher.subscribe(
        keys.health("map_mux", "gdc"), lambda k, p: health.append(decode(p, Health, k))
    )
    try:
        _wait_served(router, mux)
        robots = [Robot("r1", router, "2"), Robot("r2", router, "3"), Robot("r3", router, "3")]

        def heartbeat() -> None:  # each robot's elevator monitor, at 10 Hz
            while not stop_hb.wait(0.1):
                for r in robots:
                    r.publish_floor()

        threading.Thread(target=heartbeat, daemon=True).start()
        for r in robots:
            assert r.wait_map(r.floor, 0.0, 10.0) is not None, (
                f"{r.name} got no map of floor {r.floor}"
            )
        time.sleep(0.5)  # ten more FloorStates each: still one map per robot
        assert [len(r.maps) for r in robots] == [1, 1, 1]
        assert (
            robots[1].maps[0][2] == robots[2].maps[0][2] != robots[0].maps[0][2]
        )  # version: same floor, same map

        t = time.monotonic()
        robots[0].floor = "3"
        assert robots[0].wait_map("3", t, 5.0) is not None

        late = ZenohBus.connect(router, wait_s=10)  # a nav that starts late asks once
        ((k, p),) = late.query(keys.robot_map("r2"), timeout_s=3.0)
        assert k == keys.robot_map("r2") and decode(p, OccupancyGrid).floor_id == "3"
        assert late.query(keys.robot_map("r9"), timeout_s=3.0) == []  # unknown robot: no reply
        late.close()

        end = time.monotonic() + 5
        while not health and time.monotonic() < end:
            time.sleep(0.1)
        assert (
            health
            and health[-1].status == "degraded"
            and "floor '4' failed to load" in health[-1].detail
        )

        before = [len(r.maps) for r in robots]
        stop(mux)
        assert mux.returncode == 0
        t_restart = time.monotonic()
        mux = start_map_mux(building, router, tmp_path / "mux.log")
        for r in robots:  # no query: the next FloorState of each robot brings its map back
            assert r.wait_map(r.floor, t_restart, 30.0) is not None, (
                f"{r.name} got no map after the restart"
            )
        assert [len(r.maps) - b for r, b in zip(robots, before, strict=True)] == [1, 1, 1]
        assert [r.maps[-1][1] for r in robots] == ["3", "3", "3"]
    finally:
        stop_hb.set()
        for r in robots:
            r.bus.close()
        watcher.close()
        stop(mux)
