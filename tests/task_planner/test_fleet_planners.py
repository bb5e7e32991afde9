"""Two planners sharing one building, scripted: their claims (and poses) go from one to the
other through a lossy channel, as over the bus. Two robots calling the same car with room for
one, a robot killed mid-ride, a robot coming out of the doorway."""

from __future__ import annotations

import math

import numpy as np

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_planner import PublishClaim, TaskPlanner
from shared.msgs import ElevatorClaim, FloorState, Header, Pose2D, PoseEstimate
from tests.task_planner.conftest import Script


def robot(building_path, name: str, **cfg) -> Script:
    s = Script(building_path, **cfg)
    s.planner = TaskPlanner(s.building, TaskPlannerConfig(**cfg), name)
    s.pose(2.0 + (0.0 if name == "r1" else 1.0), 2.0, "1")
    s.planner.observe(FloorState(floor_id="1", level=1, confirmed=True))
    return s


class Channel:
    """Claims from one planner to the other, each lost with probability ``loss``."""

    def __init__(self, loss: float = 0.0, seed: int = 0) -> None:
        self.rng, self.loss, self.sent = np.random.default_rng(seed), loss, 0

    def carry(self, src: Script, dst: Script, actions: list) -> None:
        for a in actions:
            if isinstance(a, PublishClaim):
                self.sent += 1
                if self.rng.random() >= self.loss:
                    dst.planner.observe(a.claim)


def tick_both(a: Script, b: Script, ch: Channel, dt_s: float = 0.1, n: int = 1) -> None:
    for _ in range(n):
        ch.carry(a, b, a.tick(dt_s))
        ch.carry(b, a, b.tick(dt_s))


def both_at_the_open_door(a: Script, b: Script, ch: Channel, people: int) -> None:
    for s in (a, b):
        assert s.submit("3", "office_301").accepted
    tick_both(a, b, ch)
    for s in (a, b):
        assert (
            s.planner.mission.elevator.id == "A"
        )  # the nearer car: neither had heard the other yet
        s.nav("succeeded")
    tick_both(a, b, ch, 0.5, 8)  # waiting at the door, claims heard
    for s in (a, b):
        assert s.path() == ["wait_car", "wait_door"]
        s.door("open", 0.9, elevator="A")
        s.car(people=people, free_m2=3.6 - 0.4 * people, elevator="A")
    tick_both(a, b, ch, 0.5, 6)


def test_two_robots_calling_a_car_with_room_for_one_never_board_it_together(tiny_building) -> None:
    a, b = robot(tiny_building, "r1"), robot(tiny_building, "r2")
    ch = Channel(loss=0.3, seed=1)  # renewals get lost; the first claims too, sometimes
    both_at_the_open_door(a, b, ch, people=4)  # four people: room for one robot (3.6 m2 car)
    assert a.path() == ["enter", "entering"]
    assert b.path() == ["wait_car", "check_room"]
    assert "r1 first" in b.planner.last_error or "r1 going in first" in b.planner.last_error
    tick_both(a, b, ch, 0.5, 10)  # r1 boarding: r2 still waits, out of the doorway
    assert b.path() == ["wait_car", "check_room"]
    b.planner.fleet.on_pose(
        "r1",
        PoseEstimate(
            header=Header(stamp_ns=b.now_ns, robot="r1"),
            floor_id="1",
            pose=Pose2D(4.6, 9.0, -math.pi / 2),
            converged=True,
        ),
    )
    tick_both(
        a, b, ch, 0.5, 2
    )  # r1 in the car (its shared pose): no room and no spot left, r2 lets it go
    assert b.path() == ["wait_car", "wait_next"]
    b.door("closed", elevator="A")
    tick_both(a, b, ch)
    assert b.path()[0] == "wait_car" and b.path() != ["enter", "entering"]


def test_room_for_two_lets_both_board_one_through_the_door_at_a_time(tiny_building) -> None:
    a, b = robot(tiny_building, "r1"), robot(tiny_building, "r2")
    ch = Channel()
    both_at_the_open_door(a, b, ch, people=0)
    assert a.path() == ["enter", "entering"] and b.path() == ["wait_car", "check_room"]
    assert "r1 going in first" in b.planner.last_error
    b.planner.fleet.on_pose(
        "r1",
        PoseEstimate(
            header=Header(stamp_ns=b.now_ns, robot="r1"),
            floor_id="1",
            pose=Pose2D(3.95, 9.3, -math.pi / 2),
            converged=True,
        ),
    )
    b.car(people=0, elevator="A", riders_xy=())  # r1 rides at the car's left: room at its right
    tick_both(a, b, ch, 0.5, 2)
    assert b.path() == ["enter", "entering"]
    spot = b.last_goal()
    assert math.hypot(spot.x - 3.95, spot.y - 9.3) > 0.75  # its riding spot keeps clear of r1


def test_a_robot_killed_mid_ride_frees_its_car_within_the_claim_ttl(tiny_building) -> None:
    a, b = robot(tiny_building, "r1"), robot(tiny_building, "r2")
    ch = Channel()
    a.to_riding()  # r1 boards car A alone and rides to 3
    for act in a.actions:
        if isinstance(act, PublishClaim):
            b.planner.observe(act.claim)
    killed_ns = a.now_ns
    b.now_ns = a.now_ns
    assert b.submit("2", "office_201").accepted  # only car A serves floor 2
    b.tick()
    b.nav("succeeded")
    b.tick(0.5, 4)
    b.door("open", 0.9, elevator="A")
    b.car(people=4, free_m2=2.0, elevator="A")  # room for one robot only
    b.tick(0.5, 6)
    assert b.path() == ["wait_car", "check_room"] and "no room" in b.planner.last_error
    ttl = b.planner.config.claim_ttl_s
    while b.path() != ["enter", "entering"] and b.now_ns - killed_ns < (ttl + 5) * 1e9:
        b.car(people=4, free_m2=2.0, elevator="A")
        b.tick(0.5)
    assert b.path() == ["enter", "entering"]
    assert (b.now_ns - killed_ns) / 1e9 <= ttl + 1.0  # the dead robot's lease, no longer
    assert ch.sent == 0


def test_a_robot_coming_out_has_the_doorway_before_one_goes_in(tiny_building) -> None:
    """Two robots meet in a doorway: r1 rides car A down to floor 1 where r2 waits. r2 lets it
    out (its claim says it rides to floor 1, then its shared pose is in the doorway), and
    boards once r1 has released the car and left the doorway."""
    b = robot(tiny_building, "r2")
    assert b.submit("2", "office_201").accepted
    b.tick()
    b.nav("succeeded")
    b.tick(0.5, 8)

    def r1_claim(stage: str, action: str = "claim") -> None:
        b.planner.observe(
            ElevatorClaim(
                header=Header(stamp_ns=b.now_ns, robot="r1"),
                elevator_id="A",
                claimant="r1",
                from_floor="3",
                to_floor="1",
                action=action,
                stage=stage,
                expires_ns=b.now_ns + int(20e9),
                since_ns=int(1e9),
            )
        )

    def r1_pose(x: float, y: float) -> None:
        b.planner.fleet.on_pose(
            "r1",
            PoseEstimate(
                header=Header(stamp_ns=b.now_ns, robot="r1"),
                floor_id="1",
                pose=Pose2D(x, y, -math.pi / 2),
                converged=True,
            ),
        )

    r1_claim("riding")
    b.door("open", 0.9, elevator="A")
    b.car(people=0, elevator="A")
    b.tick(0.5, 6)
    assert b.path() == ["wait_car", "check_room"] and "r1 coming out first" in b.planner.last_error
    r1_claim("exiting")
    r1_pose(4.6, 7.6)  # on its way out, in front of the door line
    b.tick(0.5, 2)
    assert b.path() == ["wait_car", "check_room"]
    r1_claim("exiting", action="release")  # out of the car ...
    b.tick(0.5, 2)
    assert b.path() == ["wait_car", "check_room"], "r1 still stands in the doorway"
    r1_pose(6.5, 5.0)  # ... and out of the doorway
    b.car(people=0, elevator="A")
    b.tick(0.5, 2)
    assert b.path() == ["enter", "entering"]


def test_a_robot_queued_behind_another_waits_on_the_other_side_of_the_door(tiny_building) -> None:
    a, b = robot(tiny_building, "r1"), robot(tiny_building, "r2")
    assert a.submit("2", "office_201").accepted  # only car A serves floor 2
    a.tick()
    b.now_ns = a.now_ns + int(1e9)
    for act in a.actions:
        if isinstance(act, PublishClaim):
            b.planner.observe(act.claim)
    assert b.submit("2", "office_201").accepted
    b.tick()
    ga, gb = a.last_goal(), b.last_goal()
    assert (ga.x, ga.y) != (gb.x, gb.y) and math.hypot(
        ga.x - gb.x, ga.y - gb.y
    ) > 1.2  # not on one spot
    assert gb.y < 8.0 and ga.y < 8.0  # both in the hallway, in front of the door line (y = 8)
