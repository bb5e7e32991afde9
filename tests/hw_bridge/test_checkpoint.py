"""The simulated world across a simulator restart (``checkpoint``): what is saved comes back
into a world built from the same files, and the saved state is small enough to write often."""

from __future__ import annotations

import pickle

from services.hw_bridge import checkpoint
from services.hw_bridge.core_world import World

DT = 0.02


def _run(w: World, seconds: float) -> None:
    for _ in range(int(seconds / DT)):
        w.step(DT)


def test_a_restored_world_goes_on_exactly_as_the_saved_one(tiny_building, tmp_path):
    b, s = tiny_building
    w = World.from_files(b, s)
    w.press_hall("lift", "1", +1)
    w.set_cmd_vel("r1", 0.3, 0.1)
    _run(w, 3.0)
    f = tmp_path / "world.pkl"
    checkpoint.save(w, f)
    assert f.stat().st_size < 200_000  # the static grids are rebuilt, not saved (36 MB)
    restored = World.from_files(b, s)
    assert checkpoint.load(restored, f)
    assert restored.t_s == w.t_s
    _run(w, 2.0)
    _run(restored, 2.0)
    a, r = w.truth_robot("r1").pose, restored.truth_robot("r1").pose
    assert (a.x, a.y, a.yaw) == (r.x, r.y, r.yaw)
    assert w.truth_elevator("lift") == restored.truth_elevator("lift")


def test_a_checkpoint_of_another_building_is_refused(tiny_building, tmp_path):
    b, s = tiny_building
    w = World.from_files(b, s)
    f = tmp_path / "world.pkl"
    checkpoint.save(w, f)
    state = checkpoint.dynamic_state(w)
    state["building"] = "elsewhere"
    f.write_bytes(pickle.dumps(state))
    assert not checkpoint.load(World.from_files(b, s), f)
    f.write_bytes(b"not a pickle")
    assert not checkpoint.load(World.from_files(b, s), f)
