"""Elevator arbitration with no lift API: robots share cars through leases on the bus.

Each robot that means to ride a car publishes an ``ElevatorClaim`` on
``liftnav/building/<b>/elevator/<id>/claim`` and renews it every ``renew_s`` while it needs the
car; a claim not renewed for ``claim_ttl_s`` is dead (its robot crashed or lost its link), a
``release`` ends it at once. Nobody grants anything: every robot keeps a ``ClaimBook`` of the
claims it hears and applies the same rules to the same facts, as a distributed mutual
exclusion in the manner of Lamport's bakery (queue order = the time a robot began waiting,
ties broken by robot id), with leases (Gray and Cheriton, 1989) so that a crashed holder cannot
keep a car for ever:

1. Robots coming out first: no boarding while another robot rides this car to this floor, is
   getting out here, or shows (by the pose it shares) in the car or its doorway at this floor.
2. Room: a car's capacity is counted in robot footprints, less the people tracked in it; the
   robots riding on (or boarding) take theirs; the rest is the room left.
3. Queue: the robots waiting at the door of this car at this floor board in order of
   ``since_ns`` (when each began waiting), as many as there is room for, one through the door
   at a time (the next goes once the one before it is seen in the car). A robot still on its
   way to the door holds no place. A robot keeps its ``since_ns`` when the car leaves without
   it, so it is first next time: nobody waits for ever (fairness).
4. Settling: a claim younger than ``settle_s`` does not board, so that the claims of robots
   that called the same car at the same moment have been heard (several renewals may be lost).

Pure: claims and ``now_ns`` in, decisions out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shared.msgs import ElevatorClaim

RIDING_STAGES = ("boarding", "riding")


@dataclass(frozen=True)
class ArbitrationParams:
    claim_ttl_s: float = 20.0  # a claim not renewed this long is dead
    renew_s: float = 2.0  # renew period: ttl / renew_s - 1 renewals in a row may be lost
    settle_s: float = 3.0  # a new claim waits this long before boarding (others' claims heard)
    footprint_m2: float = 1.2  # one robot's room in a car: its size plus clearance all round
    person_m2: float = 0.4  # one person's room
    max_robots_per_car: int = 2


@dataclass
class Lease:
    """One claimant's live claim as a robot's book holds it."""

    claimant: str
    elevator_id: str
    from_floor: str
    to_floor: str
    stage: str
    since_ns: int
    expires_ns: int
    footprints: int = 1

    def alive(self, now_ns: int) -> bool:
        return now_ns < self.expires_ns

    def queue_key(self) -> tuple[int, str]:
        return (self.since_ns, self.claimant)


@dataclass(frozen=True)
class OtherRobot:
    """Another robot as this one perceives it at one floor (from its shared pose or the lidar)."""

    robot: str
    in_car: bool  # inside the car at this floor
    in_doorway: bool  # in the doorway zone in front of the door


@dataclass(frozen=True)
class Turn:
    board: bool
    reason: str
    position: int = 0  # place in the queue (0: first)
    room: int = 0  # robot footprints free in the car for the queue


@dataclass
class ClaimBook:
    """The claims one robot has heard; its own is never held here."""

    me: str
    params: ArbitrationParams = field(default_factory=ArbitrationParams)
    leases: dict[str, Lease] = field(default_factory=dict)  # claimant -> its live claim
    expired: list[str] = field(default_factory=list)  # claimants whose lease ran out (for the log)

    def hear(self, claim: ElevatorClaim, now_ns: int) -> None:
        """Take a claim or a release heard on the bus (a renewal replaces the last one)."""
        if claim.claimant == self.me or not claim.claimant:
            return
        held = self.leases.get(claim.claimant)
        if (
            held is not None
            and claim.header.stamp_ns
            and claim.expires_ns < held.expires_ns
            and claim.elevator_id == held.elevator_id
        ):
            return  # an older renewal arriving late
        if claim.action == "release":
            if held is not None and held.elevator_id == claim.elevator_id:
                del self.leases[claim.claimant]
            return
        if claim.expires_ns <= now_ns:
            return
        since = claim.since_ns or (
            held.since_ns
            if held is not None and held.elevator_id == claim.elevator_id
            else claim.header.stamp_ns or now_ns
        )
        self.leases[claim.claimant] = Lease(
            claim.claimant,
            claim.elevator_id,
            claim.from_floor,
            claim.to_floor,
            claim.stage,
            since,
            claim.expires_ns,
            max(1, claim.footprints),
        )

    def expire(self, now_ns: int) -> list[str]:
        """Drop the leases that ran out; their claimants."""
        gone = [c for c, lease in self.leases.items() if not lease.alive(now_ns)]
        for c in gone:
            del self.leases[c]
        self.expired += gone
        return gone

    def on_car(self, elevator_id: str, now_ns: int) -> list[Lease]:
        return [
            lease
            for lease in self.leases.values()
            if lease.elevator_id == elevator_id and lease.alive(now_ns)
        ]

    def claimed_cars(self, now_ns: int) -> set[str]:
        """Cars another robot holds a live claim on (a fleet spreads over the cars)."""
        return {lease.elevator_id for lease in self.leases.values() if lease.alive(now_ns)}

    def load(self, elevator_id: str, now_ns: int) -> int:
        """How many other robots claim this car."""
        return len(self.on_car(elevator_id, now_ns))


def car_capacity(car_area_m2: float, people_in_car: int, params: ArbitrationParams) -> int:
    """Robot footprints the car holds with ``people_in_car`` people in it."""
    free = car_area_m2 - max(0, people_in_car) * params.person_m2
    return max(0, min(params.max_robots_per_car, math.floor(free / params.footprint_m2 + 1e-9)))


def boarding_turn(
    me: Lease,
    others: list[Lease],
    floor: str,
    capacity: int,
    now_ns: int,
    params: ArbitrationParams,
    seen: list[OtherRobot] = (),
) -> Turn:
    """May ``me`` (waiting for its car at ``floor``) board now? The rules of the module docstring,
    applied to the live claims on the same car and the robots seen at this floor."""
    live = [
        o
        for o in others
        if o.alive(now_ns) and o.elevator_id == me.elevator_id and o.claimant != me.claimant
    ]
    coming_out = [
        o.claimant for o in live if o.to_floor == floor and o.stage in ("riding", "exiting")
    ]
    coming_out += [s.robot for s in seen if s.in_doorway and s.robot not in coming_out]
    if coming_out:
        return Turn(False, f"{', '.join(sorted(coming_out))} coming out first")
    in_car = {s.robot for s in seen if s.in_car}
    going_in = [
        o.claimant
        for o in live
        if o.stage == "boarding" and o.from_floor == floor and o.claimant not in in_car
    ]
    if going_in:
        return Turn(False, f"{', '.join(sorted(going_in))} going in first")
    claimed_inside = {o.claimant for o in live if o.stage in RIDING_STAGES}
    inside = sum(o.footprints for o in live if o.stage in RIDING_STAGES)
    inside += sum(
        1 for s in seen if s.in_car and s.robot not in claimed_inside
    )  # seen there, no claim heard
    room = capacity - inside
    if room < me.footprints:
        return Turn(
            False,
            f"no room for a robot (capacity {capacity}, {inside} robot(s) in the car)",
            room=room,
        )
    queue = sorted(
        [o for o in live if o.stage == "waiting" and o.from_floor == floor] + [me],
        key=Lease.queue_key,
    )
    pos = queue.index(me)
    ahead = sum(o.footprints for o in queue[:pos])
    if pos > 0 or ahead + me.footprints > room:  # the ones ahead go first, one at a time
        first = ", ".join(o.claimant for o in queue[:pos])
        why = f"{first} first" if pos else "no room"
        return Turn(False, f"{why} (room for {room}, place {pos + 1} in the queue)", pos, room)
    if (now_ns - me.since_ns) / 1e9 < params.settle_s:
        return Turn(False, "claim too new: hearing the other robots first", pos, room)
    return Turn(True, f"place {pos + 1} in the queue, room for {room}", pos, room)


def renew_due(last_sent_ns: int | None, now_ns: int, params: ArbitrationParams) -> bool:
    return last_sent_ns is None or (now_ns - last_sent_ns) / 1e9 >= params.renew_s
