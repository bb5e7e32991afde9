"""Every zenoh key expression of ARCHITECTURE section 2. No key literal appears anywhere else.

Robot, building, floor and service ids must be non-empty and free of key-expression syntax
(``/ * $ # ? @`` and whitespace); ``validate_id`` enforces it with an error naming the id.
"""

from __future__ import annotations

import re

ROOT = "liftnav"
ALL = f"{ROOT}/**"
_ID = re.compile(r"^[A-Za-z0-9_.:\-]+$")


class InvalidId(ValueError):
    """An id that cannot be part of a key expression."""


def validate_id(kind: str, value: str) -> str:
    if not isinstance(value, str) or not _ID.match(value):
        raise InvalidId(
            f"invalid {kind} id {value!r}: use letters, digits, '_', '-', '.', ':' only"
        )
    return value


def _robot(robot: str, *parts: str) -> str:
    return "/".join((ROOT, validate_id("robot", robot), *parts))


# --- per-robot sensor and command streams ---------------------------------------------------
def scan(robot: str) -> str:
    return _robot(robot, "sensor", "scan")


def odom(robot: str) -> str:
    return _robot(robot, "sensor", "odom")


def pressure(robot: str) -> str:
    return _robot(robot, "sensor", "pressure")


def rgbd(robot: str) -> str:
    return _robot(robot, "sensor", "rgbd")


def cmd_vel(robot: str) -> str:
    return _robot(robot, "cmd", "vel")


# --- elevator monitor -------------------------------------------------------------------------
def elevator_door(robot: str) -> str:
    return _robot(robot, "elevator", "door")


def elevator_floor(robot: str) -> str:
    return _robot(robot, "elevator", "floor")


def elevator_lantern(robot: str) -> str:
    """HallLantern: the direction lit above the car doors in the robot's camera."""
    return _robot(robot, "elevator", "lantern")


def elevator_floor_all() -> str:
    """Every robot's FloorState (map_mux subscribes to this)."""
    return f"{ROOT}/*/elevator/floor"


# --- maps, people, nav, task ------------------------------------------------------------------
def robot_map(robot: str) -> str:
    return _robot(robot, "map")


def robot_map_all() -> str:
    """Every robot's map (map_mux serves this queryable)."""
    return f"{ROOT}/*/map"


def robot_from_key(key: str) -> str:
    """The robot id of a per-robot key (``liftnav/<robot>/...``); "" when it is not one."""
    parts = key.split("/")
    return parts[1] if len(parts) >= 3 and parts[0] == ROOT and _ID.match(parts[1]) else ""


def people(robot: str) -> str:
    return _robot(robot, "people")


def nav_pose(robot: str) -> str:
    return _robot(robot, "nav", "pose")


def nav_pose_all() -> str:
    """Every robot's pose estimate (robots of a fleet see each other by the poses they share)."""
    return f"{ROOT}/*/nav/pose"


def nav_path(robot: str) -> str:
    return _robot(robot, "nav", "path")


def nav_status(robot: str) -> str:
    return _robot(robot, "nav", "status")


def nav_goal(robot: str) -> str:
    return _robot(robot, "nav", "goal")


def nav_initial_pose(robot: str) -> str:
    """Set the localisation pose (PoseEstimate), as RViz's '2D Pose Estimate'."""
    return _robot(robot, "nav", "initial_pose")


def task_status(robot: str) -> str:
    return _robot(robot, "task", "status")


def task_goal(robot: str) -> str:
    return _robot(robot, "task", "goal")


def task_cancel(robot: str) -> str:
    return _robot(robot, "task", "cancel")


def hri_request(robot: str) -> str:
    return _robot(robot, "hri", "request")


# --- building-wide (map_mux, fleet arbitration) -----------------------------------------------
def _building(building: str, *parts: str) -> str:
    return "/".join((ROOT, "building", validate_id("building", building), *parts))


def building_map(building: str, floor: str) -> str:
    return _building(building, "map", validate_id("floor", floor))


def building_maps(building: str) -> str:
    return _building(building, "map", "*")


def building_transform(building: str, floor: str) -> str:
    return _building(building, "transform", validate_id("floor", floor))


def building_transforms(building: str) -> str:
    return _building(building, "transform", "*")


def elevator_claim(building: str, elevator: str) -> str:
    return _building(building, "elevator", validate_id("elevator", elevator), "claim")


def elevator_claims(building: str) -> str:
    """Every elevator's claim key in a building (fleet arbitration)."""
    return _building(building, "elevator", "*", "claim")


def elevator_call(building: str, elevator: str) -> str:
    return _building(building, "elevator", validate_id("elevator", elevator), "call")


def elevator_calls(building: str) -> str:
    """Every elevator's call key in a building (the simulator's lift API)."""
    return _building(building, "elevator", "*", "call")


# --- simulation -------------------------------------------------------------------------------
SIM_CLOCK = f"{ROOT}/sim/clock"
SIM_TRUTH_ALL = f"{ROOT}/sim/truth/**"


def sim_clock() -> str:
    return SIM_CLOCK


def truth_robot(robot: str) -> str:
    return "/".join((ROOT, "sim", "truth", validate_id("robot", robot)))


def truth_people() -> str:
    return f"{ROOT}/sim/truth/people"


def truth_all() -> str:
    return SIM_TRUTH_ALL


def truth_elevator(elevator: str) -> str:
    return "/".join((ROOT, "sim", "truth", "elevator", validate_id("elevator", elevator)))


def sim_device_plug(robot: str) -> str:
    """DevicePlug: unplug / plug back one of a simulated robot's emulated devices."""
    return "/".join((ROOT, "sim", "device", validate_id("robot", robot)))


# --- health -----------------------------------------------------------------------------------
def health(service: str, instance: str) -> str:
    return "/".join(
        (ROOT, "health", validate_id("service", service), validate_id("instance", instance))
    )


def health_all() -> str:
    return f"{ROOT}/health/**"


def alive(service: str, instance: str) -> str:
    return "/".join(
        (ROOT, "alive", validate_id("service", service), validate_id("instance", instance))
    )


def alive_all() -> str:
    return f"{ROOT}/alive/**"


def bench(name: str) -> str:
    """Keys of the bus and recorder benchmarks (``liftnav/bench/<name>``)."""
    return "/".join((ROOT, "bench", validate_id("bench", name)))


def served_request(key: str) -> str:
    """Where a node republishes each command its queryable ``key`` answers (a NavGoal,
    TaskGoal, TaskCancel): queries are not pub/sub, so the recorder would not see them."""
    return f"{key}/request"


def served_reply(key: str) -> str:
    """Where a node republishes its reply to a command on ``key`` (NavGoalReply, TaskGoalReply)."""
    return f"{key}/reply"


def all_keys() -> str:
    return ALL


def remap(key: str, prefix_from: str, prefix_to: str) -> str:
    """Replace a leading key prefix (used by log replay's remapping)."""
    if key == prefix_from or key.startswith(prefix_from.rstrip("/") + "/"):
        return prefix_to.rstrip("/") + key[len(prefix_from.rstrip("/")) :]
    return key
