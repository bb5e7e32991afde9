"""task_planner's service spec: the mission statechart."""

from __future__ import annotations

from shared import keys
from shared.ports import Ports
from shared.service import ROBOTS_FLAG_HELP, Flag, ServiceSpec, robots_field

SPEC = ServiceSpec(
    name="task_planner",
    summary="the mission: go to the elevator, wait, enter, ride, go to the destination",
    config="services.task_planner.config:TaskPlannerConfig",
    build="services.task_planner.node:build",
    ports=Ports(
        subscribes=(
            keys.nav_pose_all,
            keys.nav_status,
            keys.elevator_door,
            keys.elevator_floor,
            keys.people,
            keys.elevator_claims,
            keys.elevator_lantern,
        ),
        publishes=(keys.task_status, keys.hri_request, keys.elevator_claims),
        serves=(keys.task_goal, keys.task_cancel),
        queries=(keys.nav_goal,),
    ),
    building="required",
    flags=(
        Flag(
            "--state-dir", "folder of the mission snapshot: a restarted planner resumes its mission"
        ),
        Flag("--robots", ROBOTS_FLAG_HELP, to_fields=robots_field),
    ),
    period_s=0.1,
)
