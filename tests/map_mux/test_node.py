"""map_mux node over InMemoryBus: per-robot switching, latched queries, building queryables,
health."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from services.map_mux.config import MapMuxConfig
from services.map_mux.node import MapMuxNode
from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode
from shared.msgs import FloorState, FloorTransform, Health, OccupancyGrid
from tests.map_mux.helpers import gdc_copy


class Fleet:
    def __init__(self, building, config=None):
        self.net = InMemoryBus.Network()
        self.robot_bus = InMemoryBus(self.net)
        self.got: dict[str, list[OccupancyGrid]] = {}
        self.health: list[Health] = []
        self.robot_bus.subscribe(
            keys.robot_map_all(),
            lambda k, p: self.got.setdefault(keys.robot_from_key(k), []).append(
                decode(p, OccupancyGrid, k)
            ),
        )
        self.robot_bus.subscribe(
            keys.health_all(), lambda k, p: self.health.append(decode(p, Health, k))
        )
        self.mux = MapMuxNode(InMemoryBus(self.net), building, config)
        self.mux.activate()

    def floor(self, robot, floor_id, **kw):
        self.robot_bus.publish(keys.elevator_floor(robot), FloorState(floor_id=floor_id, **kw))

    def floors_of(self, robot):
        return [m.floor_id for m in self.got.get(robot, [])]


def test_each_robot_gets_its_floor_the_moment_it_changes(gdc_building):
    f = Fleet(gdc_building)
    f.floor("r1", "2")
    f.floor("r2", "3")
    f.floor("r3", "3")
    for _ in range(5):  # the monitor repeats its FloorState at pressure rate: no republish
        f.floor("r1", "2")
        f.floor("r2", "")  # unsure: keeps the floor
    assert f.floors_of("r1") == ["2"] and f.floors_of("r2") == ["3"] and f.floors_of("r3") == ["3"]
    f.floor("r1", "3")
    f.floor("r2", "2")
    assert f.floors_of("r1") == ["2", "3"] and f.floors_of("r2") == ["3", "2"]
    m = f.got["r1"][-1]
    ref = f.mux.building.load_map("3")
    assert m.building == "gdc" and m.header.frame == "3/map" and m.resolution_m == ref.resolution_m
    assert np.array_equal(m.data, ref.grid) and m.origin.as_tuple() == ref.origin
    assert m.version == f.got["r3"][0].version != f.got["r2"][-1].version


def test_a_late_nav_gets_the_current_map_by_query(gdc_building):
    f = Fleet(gdc_building)
    assert f.robot_bus.query(keys.robot_map("r1")) == []  # floor unknown: no reply (not an error)
    f.floor("r1", "3")
    f.floor("r2", "2")
    ((k, p),) = f.robot_bus.query(keys.robot_map("r1"))
    assert k == keys.robot_map("r1") and decode(p, OccupancyGrid).floor_id == "3"
    every = {
        keys.robot_from_key(k): decode(p, OccupancyGrid).floor_id
        for k, p in f.robot_bus.query(keys.robot_map_all())
    }
    assert every == {"r1": "3", "r2": "2"}


def test_building_maps_and_transforms_are_served(gdc_building):
    f = Fleet(gdc_building)
    ((_, p),) = f.robot_bus.query(keys.building_map("gdc", "2"))
    assert decode(p, OccupancyGrid).data.shape == (1400, 1800)
    assert {
        decode(p, OccupancyGrid).floor_id for _, p in f.robot_bus.query(keys.building_maps("gdc"))
    } == {"2", "3"}
    ((_, p),) = f.robot_bus.query(keys.building_transform("gdc", "3"))
    t = decode(p, FloorTransform)
    assert (t.floor_id, t.to_floor, t.method) == ("3", "2", "ransac")
    assert abs(t.x) < 0.1 and abs(t.y) < 0.1 and abs(t.yaw - 0.0108) < 1e-3 and 0.2 < t.rms_m < 0.3
    ((_, p),) = f.robot_bus.query(keys.building_transform("gdc", "2"))
    assert decode(p, FloorTransform).method == "reference"
    assert f.robot_bus.query(keys.building_map("gdc", "99")) == []
    assert len(f.robot_bus.query(keys.building_transforms("gdc"))) == 2


def test_a_broken_map_degrades_health_and_the_other_floors_are_served(tmp_path):
    (tmp_path / "bad.yaml").write_text("image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    b = gdc_copy(tmp_path, [{"id": "4", "level": 4, "map": str(tmp_path / "bad.yaml")}])
    f = Fleet(b)
    h = f.health[-1]
    assert h.status == "degraded" and "floor '4' failed to load" in h.detail
    assert (
        "no transform for floor '4'" in h.detail
    )  # it shares no features with the reference either
    f.floor("r1", "4")  # a robot on the broken floor: nothing to send, reported
    f.floor("r2", "3")
    assert f.floors_of("r1") == [] and f.floors_of("r2") == ["3"]
    f.mux.tick()
    assert "robot 'r1' reports floor '4', which has no map" in f.mux.node.stats.detail
    f.floor("r1", "2")
    assert f.floors_of("r1") == ["2"]
    assert "r1" not in f.mux.mux.unknown_floor


def test_garbage_on_the_floor_key_is_counted_not_fatal(gdc_building):
    f = Fleet(gdc_building)
    f.robot_bus.publish(keys.elevator_floor("r1"), b"\x00not msgpack")
    f.floor("r1", "2")
    assert f.floors_of("r1") == ["2"]
    assert f.mux.node.stats.decode_errors[keys.elevator_floor("r1")] == 1


def test_require_confirmed_waits_for_a_confirmed_floor(gdc_building):
    f = Fleet(gdc_building, MapMuxConfig(require_confirmed=True))
    f.floor("r1", "3", confirmed=False)
    assert f.floors_of("r1") == []
    f.floor("r1", "3", confirmed=True)
    assert f.floors_of("r1") == ["3"]


def test_only_the_deployments_robots_get_maps_the_others_are_counted(gdc_building):
    f = Fleet(gdc_building, MapMuxConfig(robots=("r1", "r2")))
    f.floor("r1", "3")
    for _ in range(3):  # a robot nobody deployed (a spoofed FloorState) gets no map
        f.floor("intruder", "3")
    assert f.floors_of("r1") == ["3"] and f.floors_of("intruder") == []
    assert f.mux.node.stats.dropped["unknown_robot"] == 3


def test_a_stored_alignment_is_served(tmp_path):
    b = gdc_copy(tmp_path)
    (tmp_path / "alignment.yaml").write_text(
        yaml.safe_dump(
            {
                "building": "gdc",
                "reference_floor": "2",
                "transforms": {
                    "3": {
                        "to": "2",
                        "x": 0.5,
                        "y": -0.25,
                        "yaw": 0.01,
                        "rms_m": 0.3,
                        "method": "refine",
                    }
                },
            }
        )
    )
    f = Fleet(b)
    ((_, p),) = f.robot_bus.query(keys.building_transform("gdc", "3"))
    t = decode(p, FloorTransform)
    assert (t.x, t.y, t.yaw, t.method) == (0.5, -0.25, 0.01, "sidecar:refine")
    assert f.health[-1].status == "ok"


def test_a_malformed_alignment_file_is_reported_and_features_used(tmp_path):
    b = gdc_copy(tmp_path)
    (tmp_path / "alignment.yaml").write_text("transforms: {'3': {x: oops}}\n")
    f = Fleet(b)
    assert f.health[-1].status == "degraded" and "alignment.yaml" in f.health[-1].detail
    ((_, p),) = f.robot_bus.query(keys.building_transform("gdc", "3"))
    assert decode(p, FloorTransform).method == "ransac"


def test_an_unknown_building_file_is_a_clear_error(tmp_path):
    from shared.building import BuildingError

    with pytest.raises(BuildingError, match="not found"):
        MapMuxNode(InMemoryBus(), tmp_path / "nope.yaml")
