"""The task planner core: runs the mission statechart from observations, emits actions.

Pure: no bus, no clock. The node feeds the latest messages (``observe``), calls ``tick(now_ns)``
at a few Hz and executes the returned actions (send a nav goal, cancel nav, ask a person for
help, claim or release a car). Mission phases follow the paper (section III.A): go to the
elevator front, wait for the car, enter, ride to the target floor, go to the destination;
every failure path (timeouts with re-calls, full car, door closing mid-entry, wrong floor,
nav failure, a restarted nav, cancel) is handled here and tested with scripted inputs.
"""

from __future__ import annotations

from services.task_planner import core_guards
from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_car_view import CarView
from services.task_planner.core_chart import PHASES, MissionChart
from services.task_planner.core_fleet import FleetView, claim_stage
from services.task_planner.core_geometry import (
    choose_elevator,
    front_pose,
)
from services.task_planner.core_mission import (
    Action,
    AskHelp,
    CancelNav,
    Mission,
    Observations,
    PublishClaim,
    SendNavGoal,
)
from services.task_planner.core_nav_legs import check_nav, nav_failed
from services.task_planner.core_resume import ResumeError, restore_mission, resume_event, snapshot
from shared.building import Building
from shared.msgs import (
    DoorState,
    ElevatorClaim,
    FloorState,
    HallLantern,
    Header,
    HelpRequest,
    NavGoal,
    NavGoalReply,
    NavStatus,
    PeopleTracks,
    PoseEstimate,
    TaskGoal,
    TaskGoalReply,
    TaskStatus,
)

RESUME_WAIT_S = 15.0  # a restarted planner waits this long for the robot's pose and floor


class TaskPlanner:
    def __init__(self, building: Building, config: TaskPlannerConfig, robot: str) -> None:
        self.building = building
        self.config = config
        self.robot = robot
        self.obs = Observations()
        self.car = CarView(building, config, self.obs)
        self.fleet = FleetView(robot, config, self.obs)  # claims heard, other robots' poses
        self.mission: Mission | None = None
        self.last_error = ""
        self.outcome = "idle"
        self._actions: list[Action] = []
        self._now_ns = 0
        self._state_entered_ns = 0
        self._phase = "idle"
        self._phase_entered_ns = 0
        self._nav_goal: NavGoal | None = None
        self._nav_sent_ns = 0
        self._nav_seq = 0
        self._nav_mismatch_since: int | None = None
        self._exit_retry_ns: int | None = None
        self._nav_retry_ns: int | None = None
        self._enter_best_m: float | None = None  # deepest past the door line while entering
        self._enter_progress_ns = 0  # when entering last got ENTER_PROGRESS_M deeper
        self._help_seq = 0
        self._cancel_pending = False
        self._resume_path: list[str] | None = (
            None  # a restored mission waiting to re-enter its state
        )
        self._resume_since_ns = 0
        self.chart = MissionChart(self)

    # -- inputs ------------------------------------------------------------------------------------
    def observe(self, msg: object) -> None:
        """Take the latest message of any input type."""
        if isinstance(msg, PoseEstimate):
            self.obs.pose = msg
        elif isinstance(msg, NavStatus):
            self.obs.nav = msg
        elif isinstance(msg, DoorState):
            self.obs.on_door(msg)
        elif isinstance(msg, FloorState):
            self.obs.floor = msg
        elif isinstance(msg, PeopleTracks):
            self.obs.people = msg
        elif isinstance(msg, ElevatorClaim):
            self.fleet.book.hear(msg, self._now_ns or msg.header.stamp_ns)
            if msg.claimant != self.robot:
                if msg.action == "release":
                    self.obs.other_claims.pop(msg.claimant, None)
                else:
                    self.obs.other_claims[msg.claimant] = msg
        elif isinstance(msg, HallLantern):
            if msg.elevator_id and msg.direction != "unknown":
                self.obs.lanterns[msg.elevator_id] = msg
        elif isinstance(msg, NavGoalReply):
            self.on_nav_reply(msg)

    def current_floor(self) -> str:
        """Best belief of the robot's floor: the monitor's confirmed floor, else the pose's."""
        if self.obs.floor is not None and self.obs.floor.floor_id:
            return self.obs.floor.floor_id
        if self.obs.pose is not None and self.obs.pose.floor_id:
            return self.obs.pose.floor_id
        return ""

    # -- the API -----------------------------------------------------------------------------------
    def submit(self, goal: TaskGoal, now_ns: int) -> TaskGoalReply:
        """Accept or reject a mission. Rejections name the problem and change nothing."""
        self._now_ns = now_ns

        def reject(reason: str) -> TaskGoalReply:
            return TaskGoalReply(
                header=self._header(), goal_id=goal.goal_id, accepted=False, reason=reason
            )

        if self.mission is not None and self.outcome == "running":
            return reject(f"mission {self.mission.goal.goal_id!r} is running; cancel it first")
        if goal.floor_id not in self.building.floors:
            return reject(
                f"unknown floor {goal.floor_id!r}; "
                f"floors: {', '.join(self.building.floor_ids_by_level())}"
            )
        floor = self.building.floors[goal.floor_id]
        if goal.location:
            if goal.location not in floor.locations:
                return reject(
                    f"unknown location {goal.location!r} on floor {goal.floor_id!r}; "
                    f"known: {', '.join(sorted(floor.locations)) or '(none)'}"
                )
            target = floor.locations[goal.location]
        elif goal.pose is not None:
            target = goal.pose.as_tuple()
        else:
            return reject("goal needs a location name or a pose")
        start = self.current_floor()
        if not start:
            return reject(
                "the robot's floor is not known yet (no floor state and no pose); "
                "wait for localisation"
            )
        if start != goal.floor_id and not self.building.elevators_serving(start, goal.floor_id):
            return reject(f"no elevator serves both floor {start!r} and floor {goal.floor_id!r}")
        self.mission = Mission(goal, goal.floor_id, target, start, now_ns)
        self._nav_retry_ns = None
        self.outcome = "running"
        self.last_error = ""
        self.chart = MissionChart(self)
        self._phase, self._phase_entered_ns = "idle", now_ns
        self.chart.send("start_local" if start == goal.floor_id else "start_ride")
        return TaskGoalReply(header=self._header(), goal_id=goal.goal_id, accepted=True, reason="")

    def cancel(self, now_ns: int, goal_id: str = "") -> TaskGoalReply:
        """Cancel the running mission (``goal_id``: only if it is that one; "": whichever runs)."""
        self._now_ns = now_ns
        gid = self.mission.goal.goal_id if self.mission else ""
        if self.mission is None or self.outcome != "running":
            return TaskGoalReply(
                header=self._header(), goal_id=gid, accepted=False, reason="no mission is running"
            )
        if goal_id and goal_id != gid:
            return TaskGoalReply(
                header=self._header(),
                goal_id=goal_id,
                accepted=False,
                reason=f"mission {goal_id!r} is not running (running: {gid!r})",
            )
        self.chart.send("cancel")
        return TaskGoalReply(
            header=self._header(),
            goal_id=gid,
            accepted=True,
            reason="canceling" if self.chart.safe_stop.is_active else "canceled",
        )

    def resume(self, data: dict, now_ns: int) -> None:
        """Take up a running mission from a snapshot (``core_resume``): it re-enters its state in
        ``tick`` once the robot's pose and floor are observed. ResumeError when it cannot."""
        if data.get("outcome") != "running":
            raise ResumeError(f"the snapshot's mission is {data.get('outcome')!r}, not running")
        self.mission = restore_mission(data, self.building, self.robot)
        self.outcome, self.last_error = "running", str(data.get("last_error", ""))
        self._nav_seq, self._help_seq = int(data.get("nav_seq", 0)), int(data.get("help_seq", 0))
        self._phase, self._phase_entered_ns = str(data.get("phase", "idle")), now_ns
        self._resume_path, self._resume_since_ns = list(data.get("state_path") or ["idle"]), now_ns
        self.chart = MissionChart(self)

    def _try_resume(self) -> None:
        m, path = self.mission, self._resume_path
        assert m is not None and path is not None
        seen = self.obs.pose is not None and self.obs.floor is not None
        if not seen and self._elapsed(self._resume_since_ns) < RESUME_WAIT_S:
            return
        self._resume_path = None
        event, why = resume_event(path, m, self.obs, self.car)
        if not event:
            self.last_error = why
            self._emit(CancelNav(why))
            self._finish("failed")
            return
        if m.elevator is not None:
            self._emit(PublishClaim(self._claim("claim")))  # renew the car's claim
        self.last_error = f"resumed after a planner restart in {'/'.join(path)}"
        self.chart.send(event)

    def snapshot(self) -> dict | None:
        """The running mission as JSON (``core_resume``), None when there is none to resume."""
        if self.mission is None or self.outcome != "running" or self._resume_path is not None:
            return None
        return snapshot(self)

    def on_nav_reply(self, reply: NavGoalReply) -> None:
        if self._nav_goal is None or reply.goal_id != self._nav_goal.goal_id or reply.accepted:
            return
        nav_failed(self, f"nav rejected goal: {reply.reason}")

    # -- the tick ----------------------------------------------------------------------------------
    def tick(self, now_ns: int) -> list[Action]:
        """Turn observations and time into statechart events; return the actions to execute."""
        self._now_ns = now_ns
        if self._resume_path is not None:
            self._try_resume()
        elif self.mission is not None and self.outcome == "running":
            check_nav(self)
            self._check_state()
            if self.outcome == "running":
                self._account_phase()
                self._renew_claim()
        actions, self._actions = self._actions, []
        return actions

    def _check_state(self) -> None:
        """The guards of the active states, outermost first: ``while_<state>(in_state)`` (as
        entry actions are ``enter_<state>``) sends the event its observations call for and
        returns True when it did."""
        if self._nav_retry_ns is not None:
            if self._now_ns >= self._nav_retry_ns:
                self._nav_retry_ns = None
                self.chart.send("nav_failed")  # the leg again
            return
        in_state = self._elapsed(self._state_entered_ns)
        for state in self.chart.path():
            guard = getattr(core_guards, f"while_{state}", None)
            if guard is not None and guard(self, in_state):
                return

    def _nav_on(self, floor_id: str) -> bool:
        """Nav localises on that floor (it switches maps a moment after the monitor sees the
        floor change; a goal there before would be refused)."""
        return self.obs.pose is not None and self.obs.pose.floor_id == floor_id

    def _recall_or_give_up(self, reason: str, switch: bool = False) -> None:
        assert self.mission is not None
        if self.mission.recalls >= self.config.max_recalls:
            self._give_up(f"{reason} after {self.mission.recalls} re-calls (no help coming?)")
            return
        self.mission.recalls += 1
        if switch and self._switch_car(
            f"{reason} ({self.mission.recalls}/{self.config.max_recalls})"
        ):
            return
        self.last_error = (
            f"{reason}: asking again ({self.mission.recalls}/{self.config.max_recalls})"
        )
        self.chart.send("timeout")

    def _switch_car(self, reason: str, to=None) -> bool:
        """Wait at ``to`` (default: the next car of the lobby) instead: False if there is none."""
        m = self.mission
        assert m is not None and m.elevator is not None
        cars = self.car.lobby_cars(self.mission)
        if len(cars) < 2:
            return False
        self._emit(PublishClaim(self._claim("release")))
        m.elevator = to or cars[(cars.index(m.elevator) + 1) % len(cars)]
        self.fleet.new_car(self._now_ns)
        self.last_error = f"{reason}: waiting at elevator {m.elevator.id} instead"
        self.chart.send("switch_car")
        self._emit(
            PublishClaim(self._claim("claim"))
        )  # with its new stage (on its way to that car)
        return True

    def _give_up(self, reason: str) -> None:
        self.last_error = reason
        self.chart.send("give_up")

    # -- state entry actions (called by the chart) -------------------------------------------------
    def enter_state_common(self) -> None:
        """Every state's entry: restart the state timer."""
        self._state_entered_ns = self._now_ns

    def enter_choose(self) -> None:
        m = self.mission
        assert m is not None
        pose = self.obs.pose.pose if self.obs.pose is not None else None
        x, y = (pose.x, pose.y) if pose is not None else (0.0, 0.0)
        m.elevator = choose_elevator(
            self.building,
            m.start_floor,
            m.target_floor,
            x,
            y,
            self.fleet.book.claimed_cars(self._now_ns),
        )
        self.fleet.new_car(self._now_ns)
        if m.elevator is None:
            self.last_error = f"no elevator serves floors {m.start_floor} and {m.target_floor}"
            self.chart.send("no_elevator")
            return
        self._emit(PublishClaim(self._claim("claim")))
        self.chart.send("chosen")

    def enter_navigate_front(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        self._navigate(
            m.start_floor,
            self.car.waiting_pose(m, self.fleet.queue_slot(m, self._now_ns)),
            "normal",
        )

    def _way(self) -> str:
        """The direction the mission rides: "up" or "down"."""
        m = self.mission
        return (
            "up"
            if self.building.floors[m.target_floor].level
            > self.building.floors[m.start_floor].level
            else "down"
        )

    def enter_call(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        way = self._way()
        self._ask(
            "call",
            m.start_floor,
            way,
            "",
            f"Could you please call the elevator? I am going {way} to floor {m.target_floor}.",
        )
        for e in self.car.lobby_cars(
            self.mission
        ):  # the others too: the robot moves to one of them if ours is late or full
            if e.id != m.elevator.id:
                self._ask(
                    "call",
                    m.start_floor,
                    way,
                    "",
                    f"Could you please call elevator {e.id} too?",
                    elevator_id=e.id,
                )
        self.chart.send("called")

    def enter_entering(self) -> None:
        assert self.mission is not None
        self.mission.boardings += 1
        self.mission.boarded_at = self.mission.start_floor
        self._enter_best_m, self._enter_progress_ns = None, self._now_ns
        self._navigate_into_car()

    def _navigate_into_car(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        m.entries += 1
        self._navigate(
            m.start_floor, m.car_spot or self.car.car_pose(self.mission), "enter_elevator"
        )

    def enter_backing_out(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        # still in the hallway: an ordinary move back; on the door line: an exit through the door
        mode = (
            "exit_elevator"
            if self.car.past_door_line(self.mission, margin_m=-self.config.robot_length_m / 2)
            else "normal"
        )
        self._navigate(
            m.start_floor, self.car.waiting_pose(m, self.fleet.queue_slot(m, self._now_ns)), mode
        )

    def enter_request_floor(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        self._last_stop_floor = m.start_floor
        self._ask(
            "press",
            m.start_floor,
            "",
            m.target_floor,
            f"Could you please press {m.target_floor} for me?",
        )
        self._face_door()
        self.chart.send("requested")

    def _face_door(self) -> None:
        turn = self.car.turn_to_face_door(self.mission) if self._nav_goal is None else None
        if turn is not None:
            self.last_error = "riding facing away from the door: turning to face it"
            self._navigate(*turn, "normal")

    def enter_making_room(self) -> None:
        m = self.mission
        floor = self.obs.floor.floor_id if self.obs.floor is not None else m.start_floor
        self._navigate(
            floor, m.room_spot, "enter_elevator"
        )  # within the car: riders get no proxemic cost

    def enter_stepping_out(self) -> None:
        m = self.mission
        floor = self.obs.floor.floor_id
        m.start_floor, m.car_spot, m.stop_open_since_ns = (
            floor,
            None,
            None,
        )  # from here: a new boarding
        self._navigate(floor, self.car.exit_poses(m, floor)[0], "exit_elevator")

    def enter_exiting(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        m.exit_tries, self._exit_retry_ns = 0, None
        self._navigate(m.target_floor, self.car.exit_poses(self.mission)[0], "exit_elevator")

    def enter_relocalize(self) -> None:
        """Out of the car: its claim is released, the robots waiting for it may board."""
        self._emit(PublishClaim(self._claim("release")))

    def enter_navigate(self) -> None:
        m = self.mission
        assert m is not None
        self._navigate(m.target_floor, m.target_pose, "normal")

    def enter_safe_stop(self) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        g = self._nav_goal
        # off the door line onto the floor the robot is on (the car stands with its door open);
        # without a floor: leaving the car, the floor of its goal, entering, the start floor
        floor = self.current_floor() or (
            g.floor_id if g is not None and g.mode == "exit_elevator" else m.start_floor
        )
        self.last_error = "cancel requested on the door line: moving off it first"
        self._navigate(
            floor,
            front_pose(self.building, m.elevator, floor, self.config.front_distance_m),
            "exit_elevator",
        )

    def enter_done(self) -> None:
        self._finish("succeeded")

    def enter_failed(self) -> None:
        self._emit(CancelNav(self.last_error or "mission failed"))
        self._finish("failed")

    def enter_canceled(self) -> None:
        if self._nav_goal is not None:
            self._emit(CancelNav("mission canceled"))
        self._finish("canceled")

    # -- status ------------------------------------------------------------------------------------
    def status(self, now_ns: int) -> TaskStatus:
        m = self.mission
        end = m.ended_ns if m is not None and m.ended_ns else now_ns
        return TaskStatus(
            header=self._header(now_ns),
            goal_id=m.goal.goal_id if m else "",
            state_path=self.chart.path(),
            phase=self._phase
            if self.outcome == "running"
            else ("done" if self.outcome != "idle" else "idle"),
            elapsed_s=(end - m.accepted_ns) / 1e9 if m else 0.0,
            last_error=self.last_error,
            outcome=self.outcome,  # type: ignore[arg-type]
            floor_id=self.current_floor(),
            elevator_id=m.elevator.id if m and m.elevator else "",
            recalls=m.recalls if m else 0,
            rides=m.rides if m else 0,
            nav_goal_id=self._nav_goal.goal_id if self._nav_goal is not None else "",
        )

    def phase_durations_s(self) -> dict[str, float]:
        m = self.mission
        return {p: (m.phase_ns.get(p, 0) / 1e9 if m else 0.0) for p in PHASES}

    # -- internals ---------------------------------------------------------------------------------
    def _account_phase(self) -> None:
        path = self.chart.path()
        phase = path[0] if path else "idle"
        if phase == "safe_stop":
            phase = self._phase
        if self.mission is not None and self._phase in PHASES:
            self.mission.phase_ns[self._phase] = self.mission.phase_ns.get(self._phase, 0) + (
                self._now_ns - self._phase_entered_ns
            )
        self._phase, self._phase_entered_ns = phase, self._now_ns

    def _finish(self, outcome: str) -> None:
        self._account_phase()
        if self.mission is not None:
            self.mission.ended_ns = self._now_ns
            if self.mission.elevator is not None and self.fleet.holding:
                self._emit(PublishClaim(self._claim("release")))
        self._nav_goal = None
        self.outcome = outcome

    def _navigate(self, floor: str, pose: tuple[float, float, float], mode: str) -> None:
        m = self.mission
        assert m is not None
        self._nav_seq += 1
        goal = NavGoal(
            header=self._header(),
            goal_id=f"{m.goal.goal_id}/{self._nav_seq}",
            floor_id=floor,
            x=float(pose[0]),
            y=float(pose[1]),
            yaw=float(pose[2]),
            tolerance_m=self.config.enter_tolerance_m
            if mode == "enter_elevator"
            else self.config.goal_tolerance_m,
            mode=mode,  # type: ignore[arg-type]
            elevator_id=m.elevator.id if m.elevator else "",
            lease_s=self.config.goal_lease_s,
        )
        self._nav_goal = goal
        self._nav_sent_ns = self._now_ns
        self._nav_mismatch_since = None
        self._emit(SendNavGoal(goal))

    def _ask(
        self, action: str, floor: str, direction: str, target: str, text: str, elevator_id: str = ""
    ) -> None:
        m = self.mission
        assert m is not None and m.elevator is not None
        self._help_seq += 1
        self._emit(
            AskHelp(
                HelpRequest(
                    header=self._header(),
                    request_id=f"{m.goal.goal_id}/help{self._help_seq}",
                    elevator_id=elevator_id or m.elevator.id,
                    floor_id=floor,
                    action=action,
                    direction=direction,
                    target_floor=target,
                    text=text,  # type: ignore[arg-type]
                )
            )
        )

    def _claim(self, action: str) -> ElevatorClaim:
        m = self.mission
        assert m is not None and m.elevator is not None
        return self.fleet.claim(m, action, claim_stage(self.chart.path()), self._now_ns)

    def _renew_claim(self) -> None:
        """The car's claim is a lease: renewed while the robot waits, boards, rides, leaves."""
        m = self.mission
        stage = claim_stage(self.chart.path())
        if (
            m is not None
            and m.elevator is not None
            and stage
            and self.fleet.renew_due(self._now_ns, stage)
        ):
            self._emit(PublishClaim(self._claim("claim")))

    def _emit(self, action: Action) -> None:
        self._actions.append(action)

    def _elapsed(self, since_ns: int) -> float:
        return (self._now_ns - since_ns) / 1e9

    def _header(self, now_ns: int | None = None) -> Header:
        return Header(
            stamp_ns=self._now_ns if now_ns is None else now_ns, frame="", robot=self.robot
        )

    _last_stop_floor = ""
