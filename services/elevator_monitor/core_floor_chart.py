"""The floor monitor's statechart (the paper's state-correlated floor monitor, Fig. 4), declared
with python-statemachine: states, events and transitions only; no I/O, no clock.

    unknown                      no usable reference pressure
    at_floor                     confirmed at f0; the reference follows slow drift
    travel {                     away from f0 (the car, or the air, moved)
        riding                   pressure changing
        stopped {                pressure stable (or the car's door open)
            waiting_door         stable, door closed: not a stop yet (or back at f0)
            weighing             door open: collecting the stop's samples, deciding
            refused              the door closed before the evidence was decisive
        }
    }

Events are sent by ``core_floor.FloorMonitor``; any event with no transition from the active
state raises ``TransitionNotAllowed`` (a programming error, never silently ignored).
"""

from __future__ import annotations

from statemachine import State, StateChart
from statemachine.exceptions import TransitionNotAllowed

__all__ = ["FloorChart", "TransitionNotAllowed"]


class FloorChart(StateChart):
    allow_event_without_transition = False
    catch_errors_as_events = False

    unknown = State(initial=True)
    at_floor = State()

    class travel(State.Compound):
        riding = State(initial=True)

        class stopped(State.Compound):
            waiting_door = State(initial=True)
            weighing = State()
            refused = State()
            door_open = waiting_door.to(weighing) | refused.to(weighing)
            door_closed = weighing.to(refused)

        halt = riding.to(stopped)
        depart = stopped.to(riding)

    anchor = unknown.to(at_floor) | at_floor.to.itself()
    depart = at_floor.to(travel)
    confirm = travel.stopped.to(at_floor)
    lose = at_floor.to(unknown) | travel.to(unknown)

    def leaf(self) -> str:
        """The innermost active state's id, e.g. ``weighing``."""
        path = [s.id for s in self.configuration_path()]
        return path[-1] if path else ""

    def configuration_path(self):
        """Active states, outermost first."""
        return sorted(self.configuration, key=_depth)


def _depth(s: State) -> int:
    d, p = 0, s.parent
    while p is not None:
        d, p = d + 1, p.parent
    return d
