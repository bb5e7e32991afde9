"""The simulator builds its world from an imported Open-RMF building: the car carved into the
shaft the import drew, a ride from L1 to L2 carrying the robot into L2's own (turned) frame."""

from __future__ import annotations

import math

import pytest
import yaml

from services.hw_bridge.core_world import World
from shared.rmf import synth
from shared.rmf.importer import convert, write
from shared.rmf.model import load_rmf

DT = 0.02


@pytest.fixture
def imported(tmp_path):
    src = synth.write_synthetic(tmp_path / "synth.building.yaml")
    building = write(convert(load_rmf(src)), tmp_path / "out")
    sim = tmp_path / "sim.yaml"
    start = f"L1:11.0,{synth.DOOR_LEFT_L1[1] - 1.5},{math.pi / 2}"  # 1.5 m in front of the door
    sim.write_text(
        yaml.safe_dump(
            {
                "seed": 3,
                "people": {"per_floor": 0},
                "robot": {"start": start},
                "lidar": {"noise_m": 0.0, "dropout": 0.0},
                "camera": {"enabled": False},
            }
        )
    )
    return building, sim


def test_robot_rides_the_imported_lift_into_the_other_levels_frame(imported):
    w = World.from_files(*imported)
    stop = w.floors["L2"].cars["lift1"]
    for fid in ("L1", "L2"):  # the car is free inside the shaft the import left unknown
        x, y = w.floors[fid].cars["lift1"].interior_point(0.5, 0.5)
        assert not w.floors[fid].is_blocked([x, y])
    assert stop.width_m == synth.LIFT_W_M and stop.depth_m == synth.LIFT_D_M
    st = w.robot_state("r1")
    w.press_hall("lift1", "L1", +1)
    for _ in range(int(4.0 / DT)):
        w.step(DT)
    w.set_cmd_vel("r1", 0.4, 0.0)  # drive 2.3 m: 0.8 m into the 1.6 m car
    for _ in range(int(5.75 / DT)):
        w.step(DT)
    w.set_cmd_vel("r1", 0.0, 0.0)
    for _ in range(50):
        w.step(DT)
    assert st.in_elevator == "lift1" and st.collision_count == 0, (st.x, st.y)
    before = (st.x, st.y, st.yaw)
    w.press_car("lift1", "L2")
    for _ in range(int(30 / DT)):
        w.step(DT)
    t = w.truth_robot("r1")
    assert t.floor_id == "L2" and t.in_elevator == "lift1", t
    x, y, yaw = synth.L2_TO_L1.apply_pose(
        st.x, st.y, st.yaw
    )  # back into L1's frame: the same place
    assert (x, y) == pytest.approx(before[:2], abs=0.02) and math.cos(yaw - before[2]) > 0.9999
