"""The fleet run's measurements from scripted truth (no processes): the gap between robots,
collisions between them, double boardings, the RTF and CPU by host; and the missions each
robot gets (the same for robot i at every fleet size)."""

from __future__ import annotations

import pytest

from missions.fleet import fleet_missions, summarise
from missions.fleet_report import ROBOT_RADIUS_M, FleetCollector
from services.task_planner.core_arbitration import ArbitrationParams
from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.msgs import Clock, Collision, ElevatorTruth, Header, Health, Pose2D, RobotTruth
from tests.task_planner.conftest import write_building


@pytest.fixture
def building(tmp_path):
    return load_building(write_building(tmp_path))


def truth(
    robot: str, x: float, y: float, floor: str = "1", car: str = "", collisions: tuple = ()
) -> RobotTruth:
    return RobotTruth(
        header=Header(stamp_ns=1, robot=robot),
        floor_id=floor,
        pose=Pose2D(x, y, 0.0),
        in_elevator=car,
        collisions=list(collisions),
        collision_count=len(collisions),
    )


def test_gaps_collisions_and_double_boardings_come_from_the_truth(building) -> None:
    net = InMemoryBus.Network()
    bus, sim = InMemoryBus(net), InMemoryBus(net)
    col = FleetCollector(bus, ["r1", "r2"], building, ArbitrationParams(max_robots_per_car=2))
    col.start()
    sim.publish(keys.truth_robot("r1"), truth("r1", 1.0, 1.0))  # before measuring: not counted
    col.measuring = True
    sim.publish(keys.truth_robot("r2"), truth("r2", 3.0, 1.0))
    sim.publish(keys.truth_robot("r1"), truth("r1", 1.5, 1.0))
    assert col.min_clearance_m == pytest.approx(1.5 - 2 * ROBOT_RADIUS_M)
    hit = Collision(stamp_ns=2, floor_id="1", x=2.0, y=1.0, what="robot:r2")
    sim.publish(keys.truth_robot("r1"), truth("r1", 2.1, 1.0, collisions=(hit,)))
    sim.publish(
        keys.truth_robot("r1"), truth("r1", 2.1, 1.0, collisions=(hit,))
    )  # the same contact again
    assert col.robot_collisions == 1 and col.collision_what == ["r1-r2"]
    # both in car A (3.6 m2): with nobody else there is room for two; with four people, for one
    sim.publish("liftnav/sim/truth/elevator/A", ElevatorTruth(elevator_id="A", passengers=[]))
    sim.publish(keys.truth_robot("r1"), truth("r1", 4.4, 9.0, car="A"))
    sim.publish(keys.truth_robot("r2"), truth("r2", 4.9, 9.4, car="A"))
    assert col.double_boardings == 0
    sim.publish(
        "liftnav/sim/truth/elevator/A", ElevatorTruth(elevator_id="A", passengers=[1, 2, 3, 4])
    )
    sim.publish(keys.truth_robot("r2"), truth("r2", 4.9, 9.4, car="A"))
    sim.publish(keys.truth_robot("r2"), truth("r2", 4.9, 9.5, car="A"))  # the same boarding, once
    assert col.double_boardings == 1
    sim.publish(
        keys.sim_clock(), Clock(header=Header(stamp_ns=5, robot="r1"), real_time_factor=0.4)
    )
    sim.publish(
        keys.sim_clock(), Clock(header=Header(stamp_ns=5, robot="r2"), real_time_factor=0.4)
    )  # r2's copy
    for inst, svc, cpu in (("r1", "nav", 0.3), ("tiny", "map_mux", 0.02), ("r2", "nav", 0.5)):
        sim.publish(
            keys.health(svc, inst),
            Health(
                header=Header(stamp_ns=5),
                service=svc,
                instance=inst,
                uptime_s=10.0,
                cpu_fraction=cpu,
            ),
        )
    res = col.results()
    assert res["rtf"] == 0.4 and len(col.rtf) == 1
    assert res["cpu_by_service"] == {
        "building": {"map_mux": 0.02},
        "r1": {"nav": 0.3},
        "r2": {"nav": 0.5},
    }
    assert res["map_mux_cpu_fraction"] == 0.02


def test_robot_i_gets_the_same_start_and_missions_at_every_fleet_size(building) -> None:
    a = fleet_missions(building, 0, 3, seed=7)
    assert a == fleet_missions(building, 0, 3, seed=7) and a != fleet_missions(
        building, 1, 3, seed=7
    )
    start, missions = a
    floors = [start.split(":")[0]] + [m.split(":")[0] for m in missions]
    assert all(
        f != g for f, g in zip(floors, floors[1:], strict=False)
    )  # each mission to another floor


def test_the_summary_counts_successes_waits_and_time_per_robot() -> None:
    runs = [
        {
            "robot": "r1",
            "success": True,
            "duration_s": 100.0,
            "phase_durations_s": {"wait_car": 20.0},
        },
        {
            "robot": "r1",
            "success": True,
            "duration_s": 140.0,
            "phase_durations_s": {"wait_car": 40.0},
        },
        {
            "robot": "r2",
            "success": False,
            "duration_s": 600.0,
            "phase_durations_s": {"wait_car": 300.0},
            "last_error": "timed out",
        },
    ]
    s = summarise(runs, {"robot_collisions": 0})
    assert s["success_rate"] == 0.667 and not s["success"]
    assert s["elevator_wait_s"] == {"median": 40.0, "max": 300.0}
    assert s["mission_time_s_by_robot"] == {"r1": 120.0} and s["failures"][0]["robot"] == "r2"
