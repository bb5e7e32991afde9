"""A restarted floor monitor goes on from its saved anchor: killed while the robot entered a
car (the planner says "ride" at once), killed mid-ride, and a car that moved while it was down."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from services.elevator_monitor.anchor_file import load_anchor, save_anchor
from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.core_floor import FloorMonitor
from services.elevator_monitor.core_floor_params import FloorParams, RideStage
from services.elevator_monitor.node import ElevatorMonitorNode
from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.codec import decode
from shared.msgs import FloorState, Header, Pressure
from tests.elevator_monitor.test_core_floor import LEVELS, PPF, SERVED, Rig
from tests.elevator_monitor.test_node import hear_the_planner_riding


def restarted(r: Rig, snap: dict | None) -> FloorMonitor:
    """A fresh monitor with the deployment's initial floor 3 (as supervisord restarts it)."""
    fresh = FloorMonitor(LEVELS, SERVED, FloorParams(pressure_per_floor_pa=PPF))
    if snap is None or not fresh.resume(json.loads(json.dumps(snap))):
        fresh.start("3")
    r.mon = fresh
    return fresh


def test_killed_while_entering_a_car_the_planner_riding_does_not_revoke_the_floor():
    r = Rig("3")
    r.step(30, ("enter", "3", "A"))
    r.ride(6, task=("enter", "3", "A"))  # at floor 6 now, confirmed there
    assert r.stop_and_open(task=("enter", "6", "A")).floor_id == "6"
    r.step(30, ("enter", "6", "A"))
    snap = r.mon.snapshot()
    assert snap["stage"] == "at_floor" and snap["f0"] == "6"
    mon = restarted(r, snap)
    mon.on_task(int(r.t * 1e9), "ride", "", "A")  # the door closed: the planner rides at once
    est = r.step(10, ("ride", "", "A"))
    assert mon.state == RideStage.AT_FLOOR and est.floor_id == "6" and est.confirmed
    r.ride(9)
    assert r.stop_and_open().floor_id == "9"


def test_without_a_snapshot_the_same_restart_loses_the_floor():
    r = Rig("3")
    r.step(30, ("enter", "3", "A"))
    mon = restarted(r, None)
    mon.on_task(int(r.t * 1e9), "ride", "", "A")
    assert mon.state == RideStage.UNKNOWN


def test_killed_mid_ride_confirms_the_stop_from_the_saved_departure_reference():
    r = Rig("3")
    r.step(30)
    r.ride(4.5)
    snap = r.mon.snapshot()
    assert snap["stage"] == "travel" and snap["f0"] == "3" and snap["ref"] is not None
    mon = restarted(r, snap)
    assert mon.state == RideStage.RIDING
    r.ride(8)
    est = r.stop_and_open()
    assert est.confirmed and est.floor_id == "8"


def test_a_car_that_moved_while_the_monitor_was_down_is_weighed_not_trusted():
    r = Rig("3")
    r.step(30)
    snap = r.mon.snapshot()
    r.ride(7)  # with nobody listening
    r.step(20)
    mon = restarted(r, snap)
    assert mon.state == RideStage.AT_FLOOR  # until the first sample
    est = r.stop_and_open()
    assert mon.state == RideStage.AT_FLOOR and est.floor_id == "7" and est.confirmed


@pytest.mark.parametrize(
    "snap",
    [
        {"stage": "at_floor", "f0": "99", "p0": 1e5, "ref": None, "k_pa_m": 12, "k_sd": 1},
        {"stage": "travel", "f0": "3", "p0": 1e5, "ref": None, "k_pa_m": 12, "k_sd": 1},
        {"stage": "at_floor", "f0": "3", "p0": "nan", "ref": None, "k_pa_m": 12, "k_sd": 1},
        {"stage": "orbit", "f0": "3", "p0": 1e5, "ref": None, "k_pa_m": 12, "k_sd": 1},
    ],
)
def test_a_bad_snapshot_is_refused(snap):
    with pytest.raises(ValueError):
        FloorMonitor(LEVELS, SERVED, FloorParams(pressure_per_floor_pa=PPF)).resume(snap)


def test_anchor_file_round_trip_and_age(tmp_path):
    path = tmp_path / "state" / "a.json"
    assert load_anchor(path) is None
    assert save_anchor(path, {"stage": "at_floor", "f0": "3"})
    assert load_anchor(path)["f0"] == "3"
    data = json.loads(path.read_text())
    data["wall_time_s"] = time.time() - 500
    path.write_text(json.dumps(data))
    assert load_anchor(path) is None  # an earlier run's
    path.write_text("{not json")
    assert load_anchor(path) is None


def _pressure(probe, clock, p):
    probe.publish(
        keys.pressure("r1"), Pressure(header=Header(clock.now_ns(), "", "r1"), pressure_pa=p)
    )


def test_the_node_saves_its_anchor_and_a_restarted_node_resumes_from_it(gdc_building, tmp_path):
    b = load_building(gdc_building)
    anchor = tmp_path / "elevator_monitor_r1.json"
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(1_000_000_000)
    cfg = MonitorConfig(initial_floor="2", startup_wait_s=0.5)
    node = ElevatorMonitorNode(bus, "r1", b, cfg, clock, anchor)
    rng = np.random.default_rng(0)
    for _ in range(60):
        clock.advance(0.1)
        _pressure(probe, clock, 100500.0 + rng.normal(0, 1.0))
        node.tick()
    node.close()
    saved = json.loads(anchor.read_text())
    assert saved["stage"] == "at_floor" and saved["f0"] == "2"
    assert saved["p0"] == pytest.approx(100500.0, abs=2)

    floors: list[FloorState] = []
    probe.subscribe(keys.elevator_floor("r1"), lambda k, m: floors.append(decode(m, FloorState, k)))
    again = ElevatorMonitorNode(InMemoryBus(net), "r1", b, cfg, clock, anchor)
    hear_the_planner_riding(probe, clock)
    assert floors and all(f.floor_id == "2" and f.confirmed for f in floors)
    assert floors[-1].reference_pa == pytest.approx(saved["p0"])
    again.close()
