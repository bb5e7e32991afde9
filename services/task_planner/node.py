"""task_planner node: feeds the planner core from the bus, executes its actions.

Reads  nav/pose (its own and every other robot's), nav/status, elevator/door, elevator/floor,
       people, building elevator claims.
Serves task/goal (TaskGoal -> TaskGoalReply), task/cancel (TaskCancel -> TaskGoalReply).
Writes task/status (TaskStatus, on change and every status_period_s), hri/request
(HelpRequest), building/<b>/elevator/<id>/claim (ElevatorClaim); sends nav goals by querying
nav/goal (NavGoal -> NavGoalReply) from a worker thread so a tick never blocks.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import threading
from pathlib import Path

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_planner import (
    AskHelp,
    CancelNav,
    PublishClaim,
    SendNavGoal,
    TaskPlanner,
)
from services.task_planner.spec import SPEC
from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.clock import Clock
from shared.msgs import (
    DoorState,
    ElevatorClaim,
    FloorState,
    HallLantern,
    Header,
    NavGoal,
    NavGoalReply,
    NavStatus,
    PeopleTracks,
    PoseEstimate,
    TaskCancel,
    TaskGoal,
)
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.task_planner")


def build(ctx: ServiceContext) -> TaskPlannerNode:
    state = (
        Path(ctx.args.state_dir) / f"task_planner_{ctx.robot}.json" if ctx.args.state_dir else None
    )
    return TaskPlannerNode(ctx.bus, ctx.building, ctx.config, ctx.robot, ctx.clock, state)


class TaskPlannerNode:
    def __init__(
        self,
        bus: Bus,
        building: Building,
        config: TaskPlannerConfig,
        robot: str,
        clock: Clock,
        state_file: Path | None = None,
    ) -> None:
        self.node = Node.for_spec(SPEC, bus, robot, clock, building.name)
        self.state_file = state_file
        self.robot = robot
        self.building = building
        self.config = config
        self.planner = TaskPlanner(building, config, robot)
        self._lock = threading.Lock()
        self._nav_queue: queue.Queue[NavGoal | None] = queue.Queue()
        self._last_status = None
        self._next_status_ns = 0
        self._worker = threading.Thread(
            target=self._nav_worker, name="task_planner-nav", daemon=True
        )

    def activate(self) -> None:
        n, r = self.node, self.robot
        for key, typ in (
            (keys.nav_status(r), NavStatus),
            (keys.elevator_door(r), DoorState),
            (keys.elevator_floor(r), FloorState),
            (keys.people(r), PeopleTracks),
            (keys.elevator_claims(self.building.name), ElevatorClaim),
            (keys.elevator_lantern(r), HallLantern),
        ):
            n.subscribe(key, typ, self._observe)
        n.subscribe(keys.nav_pose_all(), PoseEstimate, self._on_pose)  # its own and the fleet's
        n.serve(keys.task_goal(r), TaskGoal, self._on_goal)
        n.serve(keys.task_cancel(r), TaskCancel, self._on_cancel)
        self._worker.start()
        n.activate()
        self._resume()

    def _resume(self) -> None:
        """A mission snapshot left by the planner before this one: take the mission up again."""
        if self.state_file is None or not self.state_file.exists():
            return
        try:
            data = json.loads(self.state_file.read_text())
            with self._lock:
                self.planner.resume(data, self.node.clock.now_ns())
            log.info(
                "resuming mission %s from %s (was in %s)",
                self.planner.mission.goal.goal_id,
                self.state_file,
                "/".join(data.get("state_path", [])),
            )
        except (
            OSError,
            ValueError,
            AttributeError,
        ) as exc:  # ResumeError, bad JSON: start without it
            log.warning("mission snapshot %s not resumed: %s", self.state_file, exc)
            self.node.stats.set_status("degraded", f"mission snapshot not resumed: {exc}")
            self.state_file.unlink(missing_ok=True)

    def _save(self) -> None:
        """The running mission to the state file (written aside, renamed: never half-written)."""
        if self.state_file is None:
            return
        with self._lock:
            snap = self.planner.snapshot()
        try:
            if snap is None:
                self.state_file.unlink(missing_ok=True)
                return
            self.state_file.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.state_file.with_suffix(".tmp")
            tmp.write_text(json.dumps(snap))
            os.replace(tmp, self.state_file)
        except OSError as exc:
            self.node.stats.dropped["state_file"] += 1
            self.node.stats.set_status(
                "degraded", f"cannot write the mission snapshot {self.state_file}: {exc}"
            )

    def _observe(self, key: str, msg) -> None:
        if isinstance(msg, ElevatorClaim) and not self._known(msg.claimant):
            return  # an invented robot's claim would hold a car for nobody
        with self._lock:
            self.planner.observe(msg)

    def _known(self, robot: str) -> bool:
        """Whether ``robot`` is one of the deployment's (any, when it lists none); the others'
        claims and poses are ignored and counted."""
        if not self.config.robots or robot in self.config.robots:
            return True
        if not self.node.stats.dropped["unknown_robot"]:
            log.warning("robot %s is not one of the deployment's robots: ignored", robot)
        self.node.stats.dropped["unknown_robot"] += 1
        return False

    def _on_pose(self, key: str, msg: PoseEstimate) -> None:
        robot = keys.robot_from_key(key)
        if not self._known(robot):
            return
        with self._lock:
            if robot == self.robot:
                self.planner.observe(msg)
            else:
                self.planner.fleet.on_pose(robot, msg)

    def _on_goal(self, key: str, goal: TaskGoal | None):
        if goal is None:
            return None
        with self._lock:
            reply = self.planner.submit(goal, self.node.clock.now_ns())
            actions = self.planner.tick(self.node.clock.now_ns())
        self._execute(actions)
        log.info(
            "goal %s to %s:%s %s%s",
            goal.goal_id,
            goal.floor_id,
            goal.location or goal.pose,
            "accepted" if reply.accepted else "rejected: ",
            reply.reason,
        )
        self._publish_status(force=True)
        return reply

    def _on_cancel(self, key: str, req: TaskCancel | None):
        with self._lock:
            reply = self.planner.cancel(
                self.node.clock.now_ns(), req.goal_id if req is not None else ""
            )
            actions = self.planner.tick(self.node.clock.now_ns())
        self._execute(actions)
        self._publish_status(force=True)
        return reply

    def tick(self) -> None:
        now = self.node.clock.now_ns()
        with self._lock:
            actions = self.planner.tick(now)
        self._execute(actions)
        self._publish_status()
        self.node.tick()

    def _execute(self, actions) -> None:
        """Carry out the core's actions; never called with the lock held (the bus may call back)."""
        for a in actions:
            if isinstance(a, SendNavGoal):
                self._nav_queue.put(a.goal)
            elif isinstance(a, CancelNav):
                self._nav_queue.put(
                    NavGoal(
                        header=Header(stamp_ns=self.node.clock.now_ns(), robot=self.robot),
                        cancel=True,
                    )
                )
            elif isinstance(a, AskHelp):
                log.info("asking for help: %s", a.request.text)
                self.node.publish(keys.hri_request(self.robot), a.request)
            elif isinstance(a, PublishClaim):
                self.node.publish(
                    keys.elevator_claim(self.building.name, a.claim.elevator_id), a.claim
                )

    def _nav_worker(self) -> None:
        while True:
            goal = self._nav_queue.get()
            if goal is None:
                return
            reply = self.node.query_one(
                keys.nav_goal(self.robot), NavGoalReply, goal, timeout_s=2.0
            )
            if reply is None:
                if not goal.cancel:
                    log.warning(
                        "nav did not answer goal %s; will resend when nav reports back",
                        goal.goal_id,
                    )
                continue
            with self._lock:
                self.planner.observe(reply)

    def _publish_status(self, force: bool = False) -> None:
        now = self.node.clock.now_ns()
        with self._lock:
            st = self.planner.status(now)
        changed = self._last_status is None or (st.state_path, st.outcome, st.last_error) != (
            self._last_status.state_path,
            self._last_status.outcome,
            self._last_status.last_error,
        )
        if force or changed or now >= self._next_status_ns:
            if changed and st.state_path:
                log.info(
                    "state %s (%s)%s",
                    "/".join(st.state_path),
                    st.outcome,
                    f": {st.last_error}" if st.last_error else "",
                )
            self.node.publish(keys.task_status(self.robot), st)
            if changed:
                self._save()
            self._last_status = st
            self._next_status_ns = now + int(self.config.status_period_s * 1e9)

    def close(self) -> None:
        self._nav_queue.put(None)
        self.node.close()
