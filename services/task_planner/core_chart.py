"""The mission statechart: the paper's five phases (section III.A, Figure 2) as compound states.

    idle
    go_to_elevator  { choose -> navigate_front }
    wait_car        { call -> wait_door -> let_out -> check_room ; wait_next }
    enter           { entering ; backing_out }
    ride            { request_floor -> riding ; making_room ; stepping_out }
    go_to_destination { wait_clear -> exiting -> relocalize -> navigate }
    safe_stop       (cancel while on the door line: finish the move off it first)
    done | failed | canceled   (final)

States and transitions are declared here and nothing else: the chart has no I/O and no
clock. Entering a state calls ``ctx.enter_<state>()`` on the planner (which queues actions).
Events are sent by the planner's ``tick`` from what it observes (nav status, door, floor,
people, time); retry and recall budgets are the planner's, which sends ``give_up`` when one
runs out. The ``resume_*`` events take a restarted planner from idle back into its mission.
"""

from __future__ import annotations

from statemachine import State, StateChart

PHASES = ("go_to_elevator", "wait_car", "enter", "ride", "go_to_destination")


class MissionChart(StateChart):
    idle = State(initial=True)

    class go_to_elevator(State.Compound):
        choose = State(initial=True)
        navigate_front = State()
        chosen = choose.to(navigate_front)
        nav_failed = navigate_front.to.itself()

    class wait_car(State.Compound):
        call = State(initial=True)
        wait_door = State()
        let_out = State()
        check_room = State()
        wait_next = State()
        called = call.to(wait_door)
        timeout = wait_door.to(call) | wait_next.to(call)
        door_opened = wait_door.to(let_out)
        exit_clear = let_out.to(check_room)
        door_closed = let_out.to(call) | check_room.to(call) | wait_next.to(call)
        no_room = check_room.to(wait_next)

    class enter(State.Compound):
        entering = State(initial=True)
        backing_out = State()
        door_closing = entering.to(backing_out)
        nav_failed = entering.to(backing_out)

    class ride(State.Compound):
        request_floor = State(initial=True)
        riding = State()
        making_room = State()  # a rider behind the robot wants out: move out of their way
        stepping_out = State()  # held at a stop with the door open: get out and call again
        requested = request_floor.to(riding)
        timeout = riding.to(request_floor)
        wrong_floor = riding.to.itself()
        make_room = riding.to(making_room)
        room_made = making_room.to(riding)
        step_out = riding.to(stepping_out) | making_room.to(stepping_out)
        step_out_failed = stepping_out.to(riding)

    class go_to_destination(State.Compound):
        wait_clear = State(initial=True)
        exiting = State()
        relocalize = State()
        navigate = State()
        clear = wait_clear.to(exiting)
        localized = relocalize.to(navigate)
        timeout = relocalize.to(navigate)
        nav_failed = navigate.to.itself()

    safe_stop = State()
    done = State(final=True)
    failed = State(final=True)
    canceled = State(final=True)

    # -- between phases --------------------------------------------------------------------------
    start_ride = idle.to(go_to_elevator)
    start_local = idle.to(go_to_destination.navigate)
    no_elevator = go_to_elevator.choose.to(failed)
    nav_ok = (
        go_to_elevator.navigate_front.to(wait_car)
        | enter.entering.to(ride)
        | enter.backing_out.to(wait_car)
        | ride.making_room.to(ride.riding)
        | ride.stepping_out.to(wait_car)
        | go_to_destination.exiting.to(go_to_destination.relocalize)
        | go_to_destination.navigate.to(done)
        | safe_stop.to(canceled)
    )
    room = wait_car.check_room.to(enter)
    give_up = (
        go_to_elevator.to(failed)
        | wait_car.to(failed)
        | enter.to(failed)
        | ride.to(failed)
        | go_to_destination.to(failed)
    )
    switch_car = wait_car.to(
        go_to_elevator.navigate_front
    )  # ours is late or full: wait at another lobby car
    at_target = ride.riding.to(go_to_destination)
    backout_failed = enter.backing_out.to(wait_car)  # nav could not back out: we are in the hallway
    boarded = enter.backing_out.to(ride) | enter.entering.to(
        ride
    )  # the door closed with the robot inside: it is riding
    exit_failed = go_to_destination.exiting.to(ride.request_floor)
    door_closed = go_to_destination.wait_clear.to(ride.request_floor)
    nav_lost = safe_stop.to(canceled)
    # a restarted planner re-enters its mission where the robot is (core_resume)
    resume_front = idle.to(go_to_elevator.navigate_front)
    resume_call = idle.to(wait_car)
    resume_entering = idle.to(enter.entering)
    resume_riding = idle.to(ride.riding)
    resume_exiting = idle.to(go_to_destination.exiting)
    resume_navigate = idle.to(go_to_destination.navigate)
    resume_canceled = idle.to(canceled)
    cancel = (
        enter.entering.to(safe_stop)
        | enter.backing_out.to(safe_stop)
        | go_to_destination.exiting.to(safe_stop)
        | idle.to(canceled)
        | go_to_elevator.to(canceled)
        | wait_car.to(canceled)
        | ride.to(canceled)
        | go_to_destination.to(canceled)
    )

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        super().__init__()

    def on_enter_state(self, state: State) -> None:
        self.ctx.enter_state_common()
        hook = getattr(self.ctx, f"enter_{state.id}", None)
        if hook is not None:
            hook()

    def path(self) -> list[str]:
        """Active states, outermost first, e.g. ['wait_car', 'wait_door']."""
        return [s.id for s in self.configuration_path()]

    def configuration_path(self) -> list[State]:
        active = list(self.configuration)
        leaf = next((s for s in active if s.is_atomic), active[-1] if active else None)
        chain: list[State] = []
        while leaf is not None:
            chain.append(leaf)
            leaf = leaf.parent
        return list(reversed(chain))
