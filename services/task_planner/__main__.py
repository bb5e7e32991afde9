"""python -m services.task_planner --config deploy/params/task_planner.yaml --building B --robot r1"""

from __future__ import annotations

import sys

from services.task_planner.config import PlannerConfig
from services.task_planner.node import TaskPlannerNode
from shared.service import ServiceContext, run_service


def build(ctx: ServiceContext) -> TaskPlannerNode:
    assert ctx.building is not None
    return TaskPlannerNode(ctx.bus, ctx.building, PlannerConfig.load(ctx.args.config), ctx.args.robot, ctx.clock)


def main(argv: list[str] | None = None) -> int:
    return run_service("task_planner", build, argv, period_s=0.1, needs_building=True)


if __name__ == "__main__":
    sys.exit(main())
