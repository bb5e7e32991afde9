"""The nav goal's lifecycle as a statechart: idle, waiting (no map or no pose), active,
recovering, succeeded, failed, canceled."""

from __future__ import annotations

from statemachine import State, StateMachine


class GoalChart(StateMachine):
    idle = State(initial=True)
    waiting = State()
    active = State()
    recovering = State()
    succeeded = State()
    failed = State()
    canceled = State()

    wait = (
        idle.to(waiting)
        | succeeded.to(waiting)
        | failed.to(waiting)
        | canceled.to(waiting)
        | waiting.to.itself()
    )
    ready = waiting.to(idle)
    start = (
        idle.to(active)
        | succeeded.to(active)
        | failed.to(active)
        | canceled.to(active)
        | active.to.itself()
        | recovering.to(active)
    )
    stuck = active.to(recovering)
    resume = recovering.to(active)
    succeed = active.to(succeeded) | recovering.to(succeeded)
    fail = active.to(failed) | recovering.to(failed) | waiting.to(failed)
    cancel = active.to(canceled) | recovering.to(canceled)
