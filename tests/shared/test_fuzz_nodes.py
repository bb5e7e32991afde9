"""Every service's node on an InMemoryBus, fed bad payloads (``shared.fuzz_payloads``) on every
key it reads: nothing escapes into the caller, every payload is either taken or counted as a
decode error, and the node still works afterwards."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.codec import DecodeError, decode, encode
from shared.fuzz_payloads import KINDS, BadPayloads, inputs
from shared.msgs import OccupancyGrid, Odometry, Pose2D, PoseEstimate
from tests.conftest import GDC_BUILDING

R = "r1"
N_DEFAULT = 250  # bad payloads per service in the default suite (more under -m slow)


class _OneBox:
    """A detector that finds one person in the middle of every frame (so fuzzed depth and
    intrinsics reach the back-projection)."""

    def detect(self, rgb):
        from services.people_tracker.core_camera import Box

        h, w = rgb.shape[:2]
        return [Box(w * 0.4, h * 0.2, w * 0.6, h * 0.9, 0.9, 0)]


def _gdc_grid():
    b = load_building(GDC_BUILDING)
    m = b.load_map("3")
    return OccupancyGrid(
        building=b.name,
        floor_id="3",
        resolution_m=m.resolution_m,
        origin=Pose2D(*m.origin),
        data=m.grid,
        version=1,
    )


def _nav(bus, peer, clock, tmp_path):
    from services.nav.config import NavConfig
    from services.nav.node import NavNode

    b = load_building(GDC_BUILDING)
    node = NavNode(bus, NavConfig(), R, b, clock)
    node.activate()
    x, y, yaw = b.floor("3").locations["200"]
    peer.publish(keys.odom(R), Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    peer.publish(
        keys.nav_initial_pose(R),
        PoseEstimate(
            floor_id="3",
            pose=Pose2D(x, y, yaw),
            covariance=list(np.diag([0.01, 0.01, 0.003]).ravel()),
        ),
    )
    peer.publish(keys.robot_map(R), _gdc_grid())
    node.step()
    return node, node.node.stats, node.tick, lambda: node.ctrl.localized


def _elevator_monitor(bus, peer, clock, tmp_path):
    from services.elevator_monitor.config import MonitorConfig
    from services.elevator_monitor.node import ElevatorMonitorNode

    node = ElevatorMonitorNode(
        bus, R, load_building(GDC_BUILDING), MonitorConfig(initial_floor="2"), clock
    )
    node.activate()
    return node, node.node.stats, node.tick, lambda: True


def _map_mux(bus, peer, clock, tmp_path):
    from services.map_mux.node import MapMuxNode

    node = MapMuxNode(bus, GDC_BUILDING, clock=clock)
    node.activate()
    return node, node.node.stats, node.tick, lambda: bool(peer.query(keys.building_map("gdc", "3")))


def _people_tracker(bus, peer, clock, tmp_path):
    from services.people_tracker.config import PeopleTrackerConfig
    from services.people_tracker.node import PeopleTrackerNode

    node = PeopleTrackerNode(
        bus,
        R,
        PeopleTrackerConfig(),
        load_building(GDC_BUILDING),
        clock,
        _OneBox(),
        camera_thread=False,
    )
    node.activate()

    def step():
        node.process_latest_frame()
        node.node.tick()

    return node, node.node.stats, step, lambda: True


def _task_planner(bus, peer, clock, tmp_path):
    from services.task_planner.config import TaskPlannerConfig
    from services.task_planner.node import TaskPlannerNode

    node = TaskPlannerNode(bus, load_building(GDC_BUILDING), TaskPlannerConfig(), R, clock)
    node.activate()
    return (
        node,
        node.node.stats,
        node.tick,
        lambda: node.planner.outcome in ("idle", "failed", "canceled", "running"),
    )


def _hw_bridge(bus, peer, clock, tmp_path):
    from services.hw_bridge.config import HwBridgeConfig
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_node import SimNode

    sim = tmp_path / "sim.yaml"
    sim.write_text(
        "seed: 3\npeople: {per_floor: 1}\nrobot: {start: '3:200'}\ncamera: {enabled: false}\n"
        "elevators: {direct_api: true}\n"
    )
    world = World.from_files(GDC_BUILDING, sim, robot=R)
    node = SimNode(bus, world, R, HwBridgeConfig(publish_rgbd=False))
    node.bridge.activate()
    return node, node.bridge.node.stats, node.step_once, lambda: world.t_s > 0


SERVICES = {
    "nav": _nav,
    "elevator_monitor": _elevator_monitor,
    "map_mux": _map_mux,
    "people_tracker": _people_tracker,
    "task_planner": _task_planner,
    "hw_bridge": _hw_bridge,
}


def _fuzz(service: str, n: int, tmp_path, seed: int = 16) -> None:
    net = InMemoryBus.Network()
    bus, peer = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(1_000_000_000)
    node, stats, step, works = SERVICES[service](bus, peer, clock, tmp_path)
    targets = inputs(R, "gdc", ["east", "west"], [service])
    sent: Counter[str] = Counter()
    sound: Counter[str] = Counter()  # payloads the codec accepts: these reach the service
    kinds: Counter[str] = Counter()
    in0, err0 = Counter(stats.msgs_in), Counter(stats.decode_errors)
    try:
        for i, case in enumerate(BadPayloads(np.random.default_rng(seed)).cases(targets, n)):
            if case.target.query:
                peer.query(case.target.key, case.payload)
            else:
                peer.publish(case.target.key, case.payload)
            sent[case.target.key] += 1
            # an empty query is a plain request without a body (Node.serve answers it)
            sound[case.target.key] += (case.target.query and not case.payload) or _decodes(
                case.payload, case.target.typ
            )
            kinds[case.kind] += 1
            if i % 10 == 9:
                clock.advance(0.1)
                step()
        clock.advance(1.0)
        step()
        assert works(), f"{service} does not work after the fuzz"
    finally:
        node.close()
    assert set(kinds) == set(KINDS)
    for key, count in sent.items():
        taken = stats.msgs_in[key] - in0[key]
        refused = stats.decode_errors[key] - err0[key]  # the node may refuse more than the codec
        assert taken == sound[key] and refused >= count - taken > 0, (
            service,
            key,
            count,
            taken,
            refused,
        )
    assert stats.report(clock.now_ns()).decode_errors == dict(
        stats.decode_errors
    )  # what Health says


def _decodes(payload: bytes, typ) -> bool:
    try:
        decode(payload, typ)
    except DecodeError:
        return False
    return True


@pytest.mark.parametrize("service", list(SERVICES))
def test_bad_payloads_on_every_input_are_counted_and_the_node_keeps_working(service, tmp_path):
    _fuzz(service, N_DEFAULT, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("service", list(SERVICES))
def test_ten_thousand_bad_payloads_per_service(service, tmp_path):
    _fuzz(service, 10_000, tmp_path, seed=1016)


def test_recorder_records_every_bad_payload_and_counts_it(tmp_path):
    from services.recorder.config import RecorderConfig
    from services.recorder.node import RecorderNode
    from shared.mcaplog import read_log

    net = InMemoryBus.Network()
    bus, peer = InMemoryBus(net), InMemoryBus(net)
    rec = RecorderNode(bus, RecorderConfig(output_dir=str(tmp_path)), R, ManualClock(1))
    rec.activate()
    targets = inputs(R, "gdc", ["east"])
    sent: Counter[str] = Counter()
    for case in BadPayloads(np.random.default_rng(3)).cases(targets, 400):
        peer.publish(case.target.key, case.payload)
        sent[case.target.key] += 1
    peer.publish(keys.odom(R), encode(Odometry()))
    sent[keys.odom(R)] += 1
    rec.close()
    got = Counter(m.key for m in read_log(tmp_path))
    assert got == sent
