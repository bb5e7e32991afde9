"""people_tracker node over InMemoryBus: scans in, PeopleTracks out; camera worker; car summary;
bad input."""

from __future__ import annotations

import math
import time

import numpy as np

from services.hw_bridge import camera
from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.node import PeopleTrackerNode
from services.people_tracker.weights import DEFAULT_DIR, check
from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.codec import decode
from shared.msgs import DoorState, Header, OccupancyGrid, PeopleTracks, Pose2D
from shared.net import wait_until
from tests.people_tracker.helpers import pose_msg, rgbd_msg, scan_msg

DT = 100_000_000
R = "r1"


def make(building=None, **cfg):
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    out: list[PeopleTracks] = []
    probe.subscribe(keys.people(R), lambda k, b: out.append(decode(b, PeopleTracks, k)))
    node = PeopleTrackerNode(
        bus,
        R,
        PeopleTrackerConfig(**{"camera_enabled": False, **cfg}),
        building,
        camera_thread=False,
    )
    node.activate()
    return node, probe, out


def drive(probe, steps, people_fn, pose=(0.0, 0.0, 0.0), floor="2", t0=0):
    rng = np.random.default_rng(0)
    for k in range(steps):
        t = t0 + k * DT
        probe.publish(keys.nav_pose(R), pose_msg(R, t, floor, pose))
        probe.publish(keys.scan(R), scan_msg(R, t, pose, people_fn(k * 0.1), rng))


def test_tracks_people_from_legs_in_map_frame():
    node, probe, out = make()
    pose = (10.0, 5.0, math.pi / 2)  # facing +y in the map
    drive(probe, 15, lambda t: [(10.0 + 0.5 * t, 8.0), (8.0, 7.0)], pose)
    last = out[-1]
    assert last.floor_id == "2" and last.header.frame == "2/map" and last.header.robot == R
    xy = sorted((round(t.x, 1), round(t.y, 1)) for t in last.tracks)
    assert len(xy) == 2
    assert math.dist(xy[0], (8.0, 7.0)) < 0.2 and math.dist(xy[1], (10.0 + 0.5 * 1.4, 8.0)) < 0.25
    mover = max(last.tracks, key=lambda t: t.x)
    assert abs(mover.vx - 0.5) < 0.25 and mover.sensors == ["legs"] and len(mover.covariance) == 16
    assert len(out) == 15  # one PeopleTracks per scan
    node.close()


def test_no_pose_means_no_output_and_degraded_health():
    node, probe, out = make()
    probe.publish(keys.scan(R), scan_msg(R, 0, (0, 0, 0), [(2.0, 0.0)]))
    assert out == [] and node.node.stats.status == "degraded"
    node.close()


def test_bad_payload_counted_not_crashing():
    node, probe, out = make()
    probe.publish(keys.scan(R), b"\x00garbage")
    probe.publish(keys.rgbd(R), b"\x93")
    assert node.node.stats.decode_errors[keys.scan(R)] == 1
    drive(probe, 3, lambda t: [(2.0, 0.0)])
    assert len(out) == 3
    node.close()


def test_static_map_drops_people_inside_walls():
    node, probe, out = make()
    grid = np.zeros((100, 100), np.int8)
    grid[:, 40:44] = 100  # a wall at x in [2.0, 2.2) with origin 0
    probe.publish(
        keys.robot_map(R),
        OccupancyGrid(
            header=Header(0, "2/map", R),
            floor_id="2",
            resolution_m=0.05,
            origin=Pose2D(0.0, 0.0, 0.0),
            data=grid,
        ),
    )
    drive(probe, 10, lambda t: [(2.1, 2.5), (1.0, 3.5)], pose=(1.0, 1.0, math.pi / 2))
    xs = [round(t.x, 1) for t in out[-1].tracks]
    # The legs in the wall go before pairing (their returns are on the map) or as a person centre
    # in the wall.
    assert xs == [1.0] and node.pipe.tracker.dropped_in_wall + node.pipe.structure_rejects >= 10
    node.close()


def test_car_summary_when_looking_into_open_car(gdc_building):
    b = load_building(gdc_building)
    node, probe, out = make(building=b, wall_filter=False)
    door = b.elevators["east"].stops["2"]  # car at y > -3.45 between x -5.45 .. -4.15
    probe.publish(
        keys.elevator_door(R),
        DoorState(header=Header(0, "", R), elevator_id="east", floor_id="2", state="open"),
    )
    drive(
        probe,
        10,
        lambda t: [(-4.4, -2.3), (-5.3, -1.9)],
        pose=(door.center[0], door.center[1] - 2.0, math.pi / 2),
    )
    car = out[-1].car
    assert car is not None and car.observed and car.elevator_id == "east"
    assert car.people_in_car == 2 and not car.doorway_blocked and not car.someone_exiting
    assert 2.9 < car.free_area_m2 < 3.7
    probe.publish(
        keys.elevator_door(R),
        DoorState(header=Header(0, "", R), elevator_id="east", floor_id="2", state="closed"),
    )
    drive(
        probe, 1, lambda t: [], pose=(door.center[0], door.center[1] - 2.0, math.pi / 2), t0=10 * DT
    )
    assert out[-1].car is None
    node.close()


def test_car_summary_of_the_open_door_in_view_among_several(gdc_building):
    """The monitor reports every door in range: the summary is of the open one, and a door no
    longer reported (out of range) stops counting."""
    b = load_building(gdc_building)
    node, probe, out = make(building=b, wall_filter=False)
    door = b.elevators["east"].stops["2"]
    pose = (door.center[0], door.center[1] - 2.0, math.pi / 2)
    for eid, state in (("east", "open"), ("west", "closed")):
        probe.publish(
            keys.elevator_door(R),
            DoorState(header=Header(0, "", R), elevator_id=eid, floor_id="2", state=state),
        )
    drive(probe, 5, lambda t: [(-4.4, -2.3)], pose=pose)
    assert (
        out[-1].car is not None
        and out[-1].car.elevator_id == "east"
        and out[-1].car.people_in_car == 1
    )
    probe.publish(
        keys.elevator_door(R),
        DoorState(header=Header(10**9, "", R), elevator_id="west", floor_id="2", state="closed"),
    )
    drive(probe, 1, lambda t: [(-4.4, -2.3)], pose=pose, t0=5 * DT)
    assert out[-1].car is None  # east's "open" is a second old
    node.close()


def test_camera_worker_feeds_tracker():
    check(DEFAULT_DIR)  # `make setup` fetches the weights: missing ones fail, never skip
    g = np.zeros((300, 300), bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    scene = camera.CameraScene(g, 0.05, (-5.0, -7.5))
    cam = camera.CameraModel()
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    out: list[PeopleTracks] = []
    probe.subscribe(keys.people(R), lambda k, b: out.append(decode(b, PeopleTracks, k)))
    node = PeopleTrackerNode(
        bus, R, PeopleTrackerConfig(legs_enabled=False, yolo_input_size=320), camera_thread=False
    )
    node.activate()
    rng = np.random.default_rng(0)
    person = camera.HumanFigure(
        1, 4.0, 0.5, 2.0, 1.75, (200, 40, 40), (40, 40, 90), (220, 180, 150), 0.3
    )
    for k in range(4):
        t = k * DT
        probe.publish(keys.nav_pose(R), pose_msg(R, t, "2", (0.0, 0.0, 0.0)))
        rgb, depth = camera.render_rgbd(scene, (0.0, 0.0, 0.0), [person], None, cam, rng)
        probe.publish(keys.rgbd(R), rgbd_msg(R, t, rgb, depth, cam.intrinsics()))
        probe.publish(
            keys.rgbd(R), rgbd_msg(R, t, rgb, depth, cam.intrinsics())
        )  # a second one replaces it
        assert node.process_latest_frame()
        probe.publish(keys.scan(R), scan_msg(R, t, (0.0, 0.0, 0.0), []))
    assert node.node.stats.dropped[keys.rgbd(R)] == 4 and node.frames_done == 4
    (tr,) = out[-1].tracks
    assert math.hypot(tr.x - 4.0, tr.y - 0.5) < 0.25 and tr.sensors == ["camera"]
    node.close()


def _empty_room_frame():
    """(rgb, depth, intrinsics) of an empty walled room."""
    check(DEFAULT_DIR)
    g = np.zeros((100, 100), bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    cam = camera.CameraModel()
    rgb, depth = camera.render_rgbd(
        camera.CameraScene(g, 0.05, (-2.5, -2.5)),
        (0.0, 0.0, 0.0),
        [],
        None,
        cam,
        np.random.default_rng(0),
    )
    return rgb, depth, cam.intrinsics()


def test_camera_thread_skips_frames_instead_of_queueing():

    rgb, depth, intr = _empty_room_frame()
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    node = PeopleTrackerNode(bus, R, PeopleTrackerConfig(legs_enabled=False), camera_thread=True)
    node.activate()
    try:
        probe.publish(keys.nav_pose(R), pose_msg(R, 0, "2", (0.0, 0.0, 0.0)))
        n = 30
        for k in range(n):  # a burst far faster than the detector
            probe.publish(keys.rgbd(R), rgbd_msg(R, k, rgb, depth, intr))
        done = wait_until(lambda: node.frames_done + node.node.stats.dropped[keys.rgbd(R)] == n, 60)
        skipped = node.node.stats.dropped[keys.rgbd(R)]
        assert done, (node.frames_done, skipped)
        assert node.frames_done >= 1 and skipped >= n // 2
        assert node.frames_done + skipped == n  # each frame either run or replaced: nothing queued
    finally:
        node.close()


def test_camera_rate_cap_bounds_detector_runs():
    import time

    rgb, depth, intr = _empty_room_frame()
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    node = PeopleTrackerNode(
        bus,
        R,
        PeopleTrackerConfig(legs_enabled=False, yolo_input_size=320, camera_max_rate_hz=2.0),
        camera_thread=True,
    )
    node.activate()
    try:
        probe.publish(keys.nav_pose(R), pose_msg(R, 0, "2", (0.0, 0.0, 0.0)))
        t_end = time.monotonic() + 2.0
        k = 0
        while time.monotonic() < t_end:  # 20 Hz of frames for 2 s
            probe.publish(keys.rgbd(R), rgbd_msg(R, k, rgb, depth, intr))
            k += 1
            time.sleep(0.05)
        assert 1 <= node.frames_done <= 5  # at most 2 Hz (+1 for the first), not 20
    finally:
        node.close()


class _NoDetector:
    """Stands in for YOLO at the seam: frames must be rejected before it is called."""

    def detect(self, rgb):
        raise AssertionError("a bad frame reached the detector")


def test_bad_camera_frames_and_odd_scans_are_counted_not_fatal():
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    node = PeopleTrackerNode(
        bus, R, PeopleTrackerConfig(), detector=_NoDetector(), camera_thread=False
    )
    node.activate()
    out: list[PeopleTracks] = []
    probe.subscribe(keys.people(R), lambda k, b: out.append(decode(b, PeopleTracks, k)))
    probe.publish(keys.nav_pose(R), pose_msg(R, 0, "2", (0.0, 0.0, 0.0)))
    good = rgbd_msg(
        R,
        0,
        np.zeros((24, 32, 3), np.uint8),
        np.zeros((24, 32), np.uint16),
        (30.0, 30.0, 16.0, 12.0),
    )
    for frame in (
        msgspec_replace(good, rgb_jpeg=b"not a jpeg"),
        msgspec_replace(good, depth_mm=np.zeros((5, 5), np.uint16)),
        msgspec_replace(good, fx=0.0),
    ):
        probe.publish(keys.rgbd(R), frame)
        assert node.process_latest_frame() is False
    assert node.node.stats.decode_errors[keys.rgbd(R)] == 3
    scan = scan_msg(R, 0, (0.0, 0.0, 0.0), [(2.0, 0.0)])
    for ranges in (
        np.zeros(0, np.float32),
        np.full(1081, np.nan, np.float32),
        np.array([1.0], np.float32),
    ):
        probe.publish(keys.scan(R), msgspec_replace(scan, ranges=ranges))
    assert len(out) == 3 and all(o.tracks == [] for o in out)
    node.close()


def msgspec_replace(msg, **changes):
    import msgspec

    return msgspec.structs.replace(msg, **changes)


def test_scan_worker_takes_the_newest_scan_and_counts_the_ones_it_skips(gdc_building):
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    out: list[PeopleTracks] = []
    probe.subscribe(keys.people(R), lambda k, p: out.append(decode(p, PeopleTracks)))
    node = PeopleTrackerNode(
        bus,
        R,
        PeopleTrackerConfig(camera_enabled=False),
        load_building(gdc_building),
        camera_thread=False,
        scan_thread=True,
    )
    node.activate()
    try:
        pose = (4.05, -5.15, 3.017)
        n = 40
        for k in range(n):  # far faster than the tracker: it must not queue them up
            t = (k + 1) * 50_000_000
            probe.publish(keys.nav_pose(R), pose_msg(R, t, "2", pose))
            probe.publish(keys.scan(R), scan_msg(R, t, pose, []))
        assert wait_until(lambda: out and out[-1].header.stamp_ns == n * 50_000_000, 30)
        skipped = node.node.stats.dropped[keys.scan(R)]
        assert skipped > 0 and len(out) + skipped == n
    finally:
        node.close()


def test_scan_worker_tracks_at_most_scan_max_rate_hz(gdc_building):
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    out: list[PeopleTracks] = []
    probe.subscribe(keys.people(R), lambda k, p: out.append(decode(p, PeopleTracks)))
    cfg = PeopleTrackerConfig(camera_enabled=False, scan_max_rate_hz=5.0)
    node = PeopleTrackerNode(
        bus, R, cfg, load_building(gdc_building), camera_thread=False, scan_thread=True
    )
    node.activate()
    try:
        pose = (4.05, -5.15, 3.017)
        probe.publish(keys.nav_pose(R), pose_msg(R, 0, "2", pose))
        probe.publish(keys.scan(R), scan_msg(R, 0, pose, []))  # the first scan's lazy loads
        assert wait_until(lambda: out, 30)
        out.clear()
        dropped0 = node.node.stats.dropped[keys.scan(R)]
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < 2.0:  # 20 Hz scans for 2 s
            k += 1
            probe.publish(keys.nav_pose(R), pose_msg(R, k * 50_000_000, "2", pose))
            probe.publish(keys.scan(R), scan_msg(R, k * 50_000_000, pose, []))
            time.sleep(0.05)
        time.sleep(0.3)
        assert 6 <= len(out) <= 12, (len(out), node.node.stats.report(0))  # about 5 Hz, not 20
        assert len(out) + node.node.stats.dropped[keys.scan(R)] - dropped0 >= k - 1
    finally:
        node.close()
