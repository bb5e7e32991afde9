"""A small two-elevator, three-floor building and a scripted driver for the planner core."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_planner import AskHelp, CancelNav, SendNavGoal, TaskPlanner
from shared.building import FloorMap, load_building, save_ros_map
from shared.msgs import (
    CarOccupancy,
    DoorState,
    FloorState,
    NavStatus,
    PeopleTracks,
    Pose2D,
    PoseEstimate,
    TaskGoal,
    Track,
)


def write_building(root: Path) -> Path:
    grid = np.zeros((200, 200), np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 100
    floors = []
    for fid, level in (("1", 1), ("2", 2), ("3", 3)):
        save_ros_map(FloorMap(grid, 0.05, (0.0, 0.0, 0.0)), root / "maps" / f"{fid}.yaml")
        floors.append(
            {
                "id": fid,
                "level": level,
                "map": f"maps/{fid}.yaml",
                "locations": {"lobby": [2.0, 2.0, 0.0], f"office_{fid}01": [8.0, 2.0, 1.57]},
            }
        )
    doc = {
        "name": "tiny",
        "floor_height_m": 4.0,
        "reference_floor": "1",
        "floors": floors,
        "elevators": [
            {
                "id": "A",
                "car_width_m": 2.0,
                "car_depth_m": 1.8,
                "stops": {f: {"door": [[4.0, 8.0], [5.2, 8.0]]} for f in ("1", "2", "3")},
            },
            {
                "id": "B",
                "car_width_m": 2.0,
                "car_depth_m": 1.8,
                "stops": {f: {"door": [[8.0, 8.0], [9.2, 8.0]]} for f in ("1", "3")},
            },
        ],
    }
    path = root / "building.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


class Script:
    """Drives a TaskPlanner with scripted observations and a manual clock."""

    def __init__(self, building_path: Path, **config) -> None:
        self.building = load_building(building_path)
        self.planner = TaskPlanner(self.building, TaskPlannerConfig(**config), "r1")
        self.now_ns = 1_000_000_000
        self.actions: list = []
        self.pose(2.0, 2.0, "1")
        self.planner.observe(FloorState(floor_id="1", level=1, confirmed=True))

    # inputs
    def pose(
        self, x: float, y: float, floor: str, converged: bool = True, yaw: float = 0.0
    ) -> None:
        self.planner.observe(
            PoseEstimate(floor_id=floor, pose=Pose2D(x, y, yaw), converged=converged)
        )

    def door(self, state: str, gamma: float = 0.0, elevator: str | None = None) -> None:
        eid = elevator or (
            self.planner.mission.elevator.id
            if self.planner.mission and self.planner.mission.elevator
            else "A"
        )
        self.planner.observe(DoorState(elevator_id=eid, state=state, gamma=gamma, sigma=0.5))

    def floor(
        self, fid: str, confirmed: bool = True, moving: bool = False, nav_follows: bool = True
    ) -> None:
        """The monitor's floor; ``nav_follows``: nav has switched to that floor's map too."""
        self.planner.observe(
            FloorState(
                floor_id=fid, confirmed=confirmed, moving=moving, level=int(fid) if fid else None
            )
        )
        p = self.planner.obs.pose
        if nav_follows and confirmed and fid and p is not None and p.floor_id != fid:
            self.pose(p.pose.x, p.pose.y, fid, p.converged, p.pose.yaw)

    def car(
        self,
        people: int = 0,
        free_m2: float = 3.6,
        blocked: bool = False,
        exiting: bool = False,
        elevator: str | None = None,
        riders_xy: tuple = (),
    ) -> None:
        eid = elevator or self.planner.mission.elevator.id
        tracks = [Track(id=i, x=x, y=y, confidence=1.0) for i, (x, y) in enumerate(riders_xy)]
        self.planner.observe(
            PeopleTracks(
                tracks=tracks,
                car=CarOccupancy(
                    elevator_id=eid,
                    people_in_car=people,
                    free_area_m2=free_m2,
                    doorway_blocked=blocked,
                    someone_exiting=exiting,
                    observed=True,
                ),
            )
        )

    def nav(self, state: str, reason: str = "") -> None:
        goal = self.last_goal()
        self.planner.observe(NavStatus(goal_id=goal.goal_id, state=state, reason=reason))

    # driving
    def submit(self, floor: str, location: str):
        return self.planner.submit(
            TaskGoal(goal_id="g1", floor_id=floor, location=location), self.now_ns
        )

    def tick(self, dt_s: float = 0.1, n: int = 1) -> list:
        out = []
        for _ in range(n):
            self.now_ns += int(dt_s * 1e9)
            out += self.planner.tick(self.now_ns)
        self.actions += out
        return out

    def path(self) -> list[str]:
        return self.planner.chart.path()

    def last_goal(self):
        goals = [a.goal for a in self.actions if isinstance(a, SendNavGoal)]
        return goals[-1]

    def helps(self) -> list:
        return [a.request for a in self.actions if isinstance(a, AskHelp)]

    def cancels(self) -> list:
        return [a for a in self.actions if isinstance(a, CancelNav)]

    # composite steps
    def to_waiting_for_door(self, floor: str = "3", location: str = "office_301") -> None:
        assert self.submit(floor, location).accepted
        self.tick()
        assert self.path() == ["go_to_elevator", "navigate_front"]
        self.nav("succeeded")
        self.tick()
        assert self.path() == ["wait_car", "wait_door"]

    def to_letting_a_full_car_go(self) -> None:
        """Waiting at the door, which opens onto a car with someone in it (``empty_only``)."""
        self.to_waiting_for_door()
        self.door("open", 0.9)
        self.car(people=1, free_m2=3.0)
        self.tick(0.5, 6)
        assert self.path() == ["wait_car", "wait_next"]

    def to_entering(self) -> None:
        """Waiting at the door, which opens onto an empty car: the robot starts entering."""
        self.to_waiting_for_door()
        self.door("open", 0.9)
        self.car(people=0)
        self.tick(0.5, 6)

    def to_riding(self) -> None:
        self.to_waiting_for_door()
        self.door("open", 0.9)
        self.tick()
        self.car(people=0)
        self.tick(0.5, 6)
        assert self.path() == ["enter", "entering"], self.path()
        self.pose(
            4.6, 9.0, "1", yaw=-math.pi / 2
        )  # at the car pose, 1 m past the door line, facing the door
        self.nav("succeeded")
        self.tick()
        assert self.path() == ["ride", "riding"]


@pytest.fixture
def tiny_building(tmp_path: Path) -> Path:
    return write_building(tmp_path)


@pytest.fixture
def script(tiny_building: Path) -> Script:
    return Script(tiny_building)
