"""people_tracker's service spec: YOLOv3-tiny on the camera and lidar legs, fused and tracked."""

from __future__ import annotations

from shared import keys
from shared.ports import Ports
from shared.service import Flag, ServiceSpec

SPEC = ServiceSpec(
    name="people_tracker",
    summary="detect and track people (camera YOLOv3-tiny + lidar legs)",
    config="services.people_tracker.config:PeopleTrackerConfig",
    build="services.people_tracker.node:build",
    ports=Ports(
        subscribes=(keys.scan, keys.rgbd, keys.nav_pose, keys.elevator_door, keys.robot_map),
        publishes=(keys.people, keys.elevator_lantern),
        queries=(keys.robot_map,),
    ),
    building="optional",
    flags=(
        Flag(
            "--no-camera",
            "lidar legs only (camera_enabled: false)",
            kind="switch",
            to_fields=lambda _: {"camera_enabled": False},
        ),
    ),
    period_s=0.2,
)
