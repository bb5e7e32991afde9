"""nav's service spec: localisation, costmaps, global planning and the local controller."""

from __future__ import annotations

from shared import keys
from shared.ports import Ports
from shared.service import Flag, ServiceSpec


def initial_pose_fields(value: str) -> dict[str, str]:
    """``--initial-pose FLOOR:LOCATION`` as the config's initial_floor and initial_location."""
    floor, _, location = value.partition(":")
    if not floor or not location:
        raise ValueError(f"--initial-pose {value!r}: give FLOOR:LOCATION, e.g. 3:200")
    return {"initial_floor": floor, "initial_location": location}


SPEC = ServiceSpec(
    name="nav",
    summary="navigation: AMCL, layered costmaps, Dijkstra/A*, timed elastic band",
    config="services.nav.config:NavConfig",
    build="services.nav.node:build",
    ports=Ports(
        subscribes=(
            keys.scan,
            keys.odom,
            keys.robot_map,
            keys.elevator_door,
            keys.people,
            keys.nav_initial_pose,
            keys.task_status,
        ),
        publishes=(keys.cmd_vel, keys.nav_pose, keys.nav_path, keys.nav_status),
        serves=(keys.nav_goal,),
        queries=(keys.robot_map, keys.building_transforms),
    ),
    building="optional",
    flags=(
        Flag(
            "--initial-pose",
            "FLOOR:LOCATION of the building file (overrides the config's)",
            to_fields=initial_pose_fields,
        ),
        Flag("--state-dir", "folder of nav's last pose: a restarted nav starts from it"),
    ),
    period_s=lambda cfg: 1.0 / cfg.controller.control_rate_hz,
)
