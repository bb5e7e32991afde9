"""elevator_monitor's service spec: door states from the lidar, the floor from the barometer."""

from __future__ import annotations

from shared import keys
from shared.ports import Ports
from shared.service import Flag, ServiceSpec

SPEC = ServiceSpec(
    name="elevator_monitor",
    summary="lidar door state and barometric floor state of one robot",
    config="services.elevator_monitor.config:MonitorConfig",
    build="services.elevator_monitor.node:build",
    ports=Ports(
        subscribes=(keys.scan, keys.pressure, keys.nav_pose, keys.task_status),
        publishes=(keys.elevator_door, keys.elevator_floor),
    ),
    building="required",
    flags=(
        Flag(
            "--initial-floor",
            "the floor the robot starts on (overrides initial_floor)",
            field="initial_floor",
        ),
        Flag(
            "--state-dir",
            "folder of the floor anchor: a restarted monitor goes on from its floor and pressure",
        ),
    ),
    period_s=0.05,
)
