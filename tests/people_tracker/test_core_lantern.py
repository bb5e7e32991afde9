"""Hall-lantern reader on frames the simulator's camera renders (render_rgbd, its blur, JPEG at
the simulator's quality): up / down / none read at 3-6.5 m and under pose error; hidden by a
person or a wall, out of frame, too far, or seen from inside the car: not in view."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from services.hw_bridge.camera import (
    CameraModel,
    CameraScene,
    HumanFigure,
    LanternBox,
    render_rgbd,
)
from services.hw_bridge.core_sim_camera import encode_jpeg
from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.core_lantern import (
    Camera,
    LanternParams,
    decode_rgb,
    floor_doors,
    read_frame,
    read_lanterns,
)
from shared.building import Door, FloorMap, save_ros_map
from shared.config import ConfigError
from shared.geometry import SE2
from shared.msgs import Header, Pose2D, RGBDFrame

RES = 0.05
DOOR = Door((7.0, 3.5), (7.0, 2.5))  # left, right as seen from the hall (x < 7); car at x > 7
LIT = {"up": +1, "down": -1, "none": 0}
P = LanternParams()


def _scene(wall_at_x: float | None = None) -> CameraScene:
    """A 10 x 6 m room, a wall at x = 7.0-7.2 with the 1 m doorway (y 2.5-3.5) into the car;
    ``wall_at_x``: a 2 m wide partition across the view at that x."""
    h, w = int(6.0 / RES), int(10.0 / RES)
    b = np.zeros((h, w), bool)
    b[:4], b[-4:], b[:, :4], b[:, -4:] = True, True, True, True
    b[:, int(7.0 / RES) : int(7.2 / RES)] = True
    b[int(2.5 / RES) : int(3.5 / RES), int(7.0 / RES) : int(7.2 / RES)] = False
    if wall_at_x is not None:
        b[int(2.0 / RES) : int(4.0 / RES), int(wall_at_x / RES) : int(wall_at_x / RES) + 3] = True
    return CameraScene(b, RES, (0.0, 0.0))


def _box(door: Door, lit: int) -> LanternBox:
    """The lantern as the simulator draws it for ``door`` (core_sim_camera.lanterns)."""
    nx, ny = door.inward_normal
    return LanternBox(*door.lantern_xyz, door.along, (-nx, -ny), lit)


def _frame(pose, shown: str, people=(), scene=None, seed=1):
    """(rgb after JPEG, depth_mm, Camera at ``pose``) of the simulator's camera."""
    cam = CameraModel()
    rgb, depth = render_rgbd(
        scene or _scene(),
        pose,
        list(people),
        None,  # door open: the car behind, the lintel above it
        cam,
        np.random.default_rng(seed),
        lanterns=[_box(DOOR, LIT[shown])],
        door_lines=np.array([[DOOR.left, DOOR.right]]),
    )
    rgb = decode_rgb(encode_jpeg(rgb, 80))
    return rgb, depth, Camera(SE2(*pose), cam.mount_height_m, *cam.intrinsics())


def _read(pose, shown, read_pose=None, **kw):
    rgb, depth, cam = _frame(pose, shown, **kw)
    if read_pose is not None:
        cam = Camera(SE2(*read_pose), cam.height_m, cam.fx, cam.fy, cam.cx, cam.cy)
    return read_lanterns(rgb, depth, cam, [("A", DOOR)], P)


def _facing(distance_m: float, lateral_m: float = 0.0) -> tuple[float, float, float]:
    """A camera ``distance_m`` in front of the door, ``lateral_m`` to the side, facing it."""
    x, y = 7.0 - distance_m, 3.0 + lateral_m
    return (x, y, math.atan2(3.0 - y, 7.0 - x))


@pytest.mark.parametrize("shown", ["up", "down", "none"])
@pytest.mark.parametrize(("distance_m", "lateral_m"), [(3.3, 0.0), (4.5, 1.2), (6.5, -0.8)])
def test_reads_what_the_lantern_shows(shown, distance_m, lateral_m):
    (r,) = _read(_facing(distance_m, lateral_m), shown)
    assert r.elevator_id == "A" and r.direction == shown and r.confidence > 0.6
    assert r.range_m == pytest.approx(math.hypot(distance_m - 0.03, lateral_m), abs=0.01)
    lit, unlit = (r.up_score, r.down_score) if shown == "up" else (r.down_score, r.up_score)
    if shown != "none":
        assert lit > 2 * P.lit_threshold and unlit < 0.5 * P.lit_threshold


def test_reads_through_the_localizers_error():
    true = _facing(5.0, 0.5)
    for dx, dy, dyaw in ((0.05, -0.05, 0.017), (-0.05, 0.05, -0.017), (0.0, 0.08, 0.0)):
        off = (true[0] + dx, true[1] + dy, true[2] + dyaw)
        for shown in ("up", "down"):
            (r,) = _read(true, shown, read_pose=off)
            assert r.direction == shown, (dx, dy, dyaw, r)


def test_a_person_in_front_hides_it_and_a_green_shirt_is_no_arrow():
    green = (40, 230, 90)  # the lit UP colour
    person = HumanFigure(1, 5.2, 3.0, math.pi, 1.9, green, (30, 30, 40), (220, 180, 150), 0.5)
    assert _read(_facing(3.5), "none", people=[person]) == []  # not "none": unknown
    assert _read(_facing(3.5), "down", people=[person]) == []
    beside = HumanFigure(2, 5.0, 3.6, math.pi, 1.9, green, (30, 30, 40), (220, 180, 150), 0.5)
    (r,) = _read(_facing(3.5), "none", people=[beside])
    assert r.direction == "none"


def test_a_wall_in_front_hides_it():
    assert _read(_facing(4.0), "up", scene=_scene(wall_at_x=4.5)) == []
    (r,) = _read(_facing(4.0), "up", scene=_scene())
    assert r.direction == "up"


def test_out_of_view_gives_nothing():
    assert _read((3.0, 3.0, math.pi), "up") == []  # facing away
    assert _read((3.0, 3.0, 0.7), "up") == []  # turned: the lantern is off the frame's side
    assert _read((5.2, 3.0, 0.0), "up") == []  # 1.8 m: above the frame's top edge
    assert _read((9.0, 3.0, math.pi), "up") == []  # from inside the car: the back of its wall
    far = LanternParams(max_range_m=3.0)
    rgb, depth, cam = _frame(_facing(4.0), "up")
    assert read_lanterns(rgb, depth, cam, [("A", DOOR)], far) == []
    assert read_lanterns(rgb, depth, cam, [("A", DOOR)], P)[0].direction == "up"


def test_read_frame_uses_the_mount_and_refuses_bad_frames():
    pose = _facing(4.0, 0.3)
    rgb, depth, cam = _frame(pose, "down")
    mount = Pose2D(0.1, 0.0, 0.0)
    robot = SE2(*pose) @ SE2(0.1, 0.0, 0.0).inverse()
    msg = RGBDFrame(
        header=Header(0, "camera", "r1"),
        width=320,
        height=240,
        rgb_jpeg=encode_jpeg(rgb, 95),
        depth_mm=depth,
        fx=cam.fx,
        fy=cam.fy,
        cx=cam.cx,
        cy=cam.cy,
        mount=mount,
    )
    (r,) = read_frame(msg, robot, [("A", DOOR)], P)
    assert r.direction == "down"
    with pytest.raises(ValueError, match="rgb_jpeg"):
        read_frame(msg.__class__(**{**_fields(msg), "rgb_jpeg": b"\xff\xd8junk"}), robot,
                   [("A", DOOR)], P)  # fmt: skip
    with pytest.raises(ValueError, match="differ in size"):
        read_frame(msg.__class__(**{**_fields(msg), "depth_mm": depth[:10]}), robot,
                   [("A", DOOR)], P)  # fmt: skip


def _fields(msg) -> dict:
    return {f: getattr(msg, f) for f in msg.__struct_fields__}


def test_floor_doors_and_config(tmp_path):
    for fid in ("1", "2"):
        g = np.zeros((40, 40), np.int8)
        save_ros_map(FloorMap(g, 0.1, (0.0, 0.0, 0.0)), tmp_path / f"{fid}.yaml")
    stop = {"door": [[1.0, 3.0], [2.0, 3.0]], "lantern": [1.5, 2.95, 2.3]}
    doc = {
        "name": "t",
        "floor_height_m": 4.0,
        "reference_floor": "1",
        "floors": [{"id": f, "level": i, "map": f"{f}.yaml"} for i, f in enumerate(("1", "2"))],
        "elevators": [{"id": "A", "car_width_m": 1.0, "car_depth_m": 1.0, "stops": {"1": stop}}],
    }
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(doc))
    from shared.building import load_building

    b = load_building(tmp_path / "b.yaml")
    assert [(e, d.lantern_xyz) for e, d in floor_doors(b, "1")] == [("A", (1.5, 2.95, 2.3))]
    assert floor_doors(b, "2") == [] and floor_doors(None, "1") == []
    with pytest.raises(ConfigError, match="lantern.max_occluded_fraction"):
        PeopleTrackerConfig(lantern=LanternParams(max_occluded_fraction=1.5))
    with pytest.raises(ConfigError, match="lantern.lit_threshold"):
        PeopleTrackerConfig(lantern=LanternParams(lit_threshold=0.0))


def _room_building(tmp_path):
    """Two floors, a 19 x 9.4 m hall each; elevator A's door on the hall's far wall (y = 9.9)."""
    g = np.full((260, 400), 100, np.int8)
    g[10:198, 10:390] = 0
    for fid in ("1", "2"):
        save_ros_map(FloorMap(g, 0.05, (0.0, 0.0, 0.0)), tmp_path / f"maps/{fid}.yaml")
    door = {"door": [[8.5, 9.9], [9.7, 9.9]]}
    doc = {
        "name": "hall",
        "floor_height_m": 4.0,
        "reference_floor": "1",
        "floors": [
            {
                "id": f,
                "level": i,
                "map": f"maps/{f}.yaml",
                "locations": {"hall": [9.1, 5.9, 1.5708]},
            }
            for i, f in enumerate(("1", "2"), start=1)
        ],
        "elevators": [
            {"id": "A", "car_width_m": 2.0, "car_depth_m": 1.8, "stops": {"1": door, "2": door}}
        ],
    }
    (tmp_path / "building.yaml").write_text(yaml.safe_dump(doc))
    sim = {"seed": 3, "people": {"per_floor": 0}, "robot": {"start": "1:hall"}}
    (tmp_path / "sim.yaml").write_text(yaml.safe_dump(sim))
    return tmp_path / "building.yaml", tmp_path / "sim.yaml"


def test_node_publishes_the_lantern_of_a_rendered_frame(tmp_path):
    from services.hw_bridge.core_world import World
    from services.people_tracker.node import PeopleTrackerNode
    from shared import keys
    from shared.building import load_building
    from shared.bus import InMemoryBus
    from shared.codec import decode
    from shared.msgs import HallLantern, PoseEstimate

    bpath, spath = _room_building(tmp_path)
    world = World.from_files(bpath, spath, robot="r1")
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    got: list[HallLantern] = []
    probe.subscribe(keys.elevator_lantern("r1"), lambda k, b: got.append(decode(b, HallLantern, k)))
    cfg = PeopleTrackerConfig(camera_enabled=False)
    node = PeopleTrackerNode(bus, "r1", cfg, load_building(bpath), camera_thread=False)
    node.activate()

    def look() -> None:
        st = world.robot_state("r1")
        pose = PoseEstimate(
            header=Header(world.stamp_ns, "1/map", "r1"),
            floor_id="1",
            pose=Pose2D(st.x, st.y, st.yaw),
            converged=True,
        )
        probe.publish(keys.nav_pose("r1"), pose)
        probe.publish(keys.rgbd("r1"), world.rgbd("r1"))

    look()
    assert [(m.elevator_id, m.direction) for m in got] == [("A", "none")]  # car away, unlit
    world.press_hall("A", "1", +1)
    world.press_car("A", "2")
    while not (world.cars["A"].at_floor == "1" and world.cars["A"].door > 0.3):
        world.step(0.05)
        assert world.t_s < world.cfg.start_time_s + 60
    truth = world.truth_elevator("A")
    assert truth.lantern == +1 and truth.lantern_floor_id == "1"
    look()
    m = got[-1]
    assert (m.elevator_id, m.floor_id, m.direction) == ("A", "1", "up") and m.confidence > 0.6
    assert m.header.stamp_ns == world.stamp_ns and m.header.frame == "1/map"
    world.set_cmd_vel("r1", 0.0, 2.0)  # turn away: the lantern leaves the view, nothing is sent
    for _ in range(40):
        world.step(0.05)
    n = len(got)
    look()
    assert len(got) == n
    node.close()
