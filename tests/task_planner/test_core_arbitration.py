"""Elevator arbitration without a lift API (core_arbitration): leases under message loss, two
robots calling the same car, a robot killed mid-ride, a robot coming out of the doorway, and
fairness; pure, with a manual clock."""

from __future__ import annotations

import numpy as np

from services.task_planner.core_arbitration import (
    ArbitrationParams,
    ClaimBook,
    Lease,
    OtherRobot,
    boarding_turn,
    car_capacity,
)
from shared.msgs import ElevatorClaim, Header

S = 1_000_000_000
P = ArbitrationParams(
    claim_ttl_s=20.0, renew_s=2.0, settle_s=3.0, footprint_m2=1.2, max_robots_per_car=2
)


def claim(
    robot: str,
    now_ns: int,
    car: str = "A",
    stage: str = "waiting",
    since_ns: int = 0,
    frm: str = "1",
    to: str = "3",
    action: str = "claim",
) -> ElevatorClaim:
    return ElevatorClaim(
        header=Header(stamp_ns=now_ns, robot=robot),
        elevator_id=car,
        claimant=robot,
        from_floor=frm,
        to_floor=to,
        action=action,
        expires_ns=now_ns + int(P.claim_ttl_s * S),
        stage=stage,
        since_ns=since_ns or now_ns,
    )


def lease(
    robot: str, since_s: float, now_s: float, stage: str = "waiting", frm: str = "1", to: str = "3"
) -> Lease:
    return Lease(robot, "A", frm, to, stage, int(since_s * S), int((now_s + P.claim_ttl_s) * S))


def test_a_lease_renewed_through_heavy_message_loss_stays_and_expires_once_renewals_stop() -> None:
    rng = np.random.default_rng(3)
    book = ClaimBook("r2", P)
    heard = 0
    for k in range(300):  # r1 renews every 2 s for 600 s; 60 % of its renewals are lost
        now = k * int(P.renew_s * S)
        if rng.random() > 0.6:
            book.hear(claim("r1", now, since_ns=1), now)
            heard += 1
        assert book.expire(now) == [] if k > 0 and heard else True
        if heard:
            assert book.load("A", now) == 1, f"the lease lapsed at {now / S:.0f} s"
    last = 299 * int(P.renew_s * S)
    stopped = last + int(P.renew_s * S)
    # the robot dies: no renewals; its lease ends within claim_ttl_s of its last renewal heard
    book_times = [stopped + int(t * S) for t in np.arange(0.0, 25.0, 0.5)]
    gone_at = next(t for t in book_times if book.expire(t) == ["r1"])
    assert gone_at - last <= int(P.claim_ttl_s * S) + S
    assert book.load("A", gone_at) == 0 and book.claimed_cars(gone_at) == set()


def test_a_late_old_renewal_does_not_shorten_a_lease_and_a_release_ends_it() -> None:
    book = ClaimBook("r2", P)
    book.hear(claim("r1", 10 * S, since_ns=5 * S), 10 * S)
    book.hear(claim("r1", 4 * S, since_ns=5 * S), 10 * S)  # delivered late, out of order
    assert book.leases["r1"].expires_ns == 30 * S and book.leases["r1"].since_ns == 5 * S
    book.hear(claim("r1", 11 * S, action="release"), 11 * S)
    assert book.load("A", 11 * S) == 0
    book.hear(claim("r2", 11 * S), 11 * S)  # its own claims are not in its own book
    assert "r2" not in book.leases


def test_two_robots_calling_the_same_one_robot_car_agree_on_who_boards() -> None:
    """Both began waiting at once: each applies the same rules to the same claims, so exactly one
    boards (the tie goes by robot id), the other waits for the next visit of the car."""
    now = 10.0
    r1, r2 = lease("r1", 5.0, now), lease("r2", 5.0, now)
    cap = car_capacity(2.0 * 1.6, 1, P)  # one person in a 3.2 m2 car: room for 2 robots
    assert cap == 2
    one = car_capacity(2.0 * 1.6, 3, P)  # three people: room for one robot
    assert one == 1
    t1 = boarding_turn(r1, [r2], "1", one, int(now * S), P)
    t2 = boarding_turn(r2, [r1], "1", one, int(now * S), P)
    assert (t1.board, t2.board) == (True, False) and "r1 first" in t2.reason
    # room for two: both board, one through the door at a time
    assert boarding_turn(r1, [r2], "1", cap, int(now * S), P).board
    r1_boarding = lease("r1", 5.0, now, stage="boarding")
    t = boarding_turn(r2, [r1_boarding], "1", cap, int(now * S), P)
    assert not t.board and "r1 going in first" in t.reason
    r1_in = [OtherRobot("r1", in_car=True, in_doorway=False)]  # its shared pose: in the car
    assert boarding_turn(r2, [r1_boarding], "1", cap, int(now * S), P, r1_in).board
    approaching = lease("r3", 1.0, now, stage="approaching")  # first to claim, still on its way
    assert boarding_turn(r2, [approaching], "1", 1, int(now * S), P).board  # holds no place


def test_a_robot_boarding_or_riding_takes_its_room_none_boards_a_car_with_room_for_one() -> None:
    now = 20.0
    waiting = lease("r2", 1.0, now)
    boarding = lease("r1", 2.0, now, stage="boarding")
    assert not boarding_turn(waiting, [boarding], "1", 1, int(now * S), P).board
    riding_on = lease(
        "r1", 2.0, now, stage="riding", frm="0", to="5"
    )  # passes this floor to floor 5
    t = boarding_turn(waiting, [riding_on], "1", 1, int(now * S), P)
    assert not t.board and "no room" in t.reason
    assert boarding_turn(waiting, [riding_on], "1", 2, int(now * S), P).board
    # a robot seen in the car by its shared pose but whose claim was never heard counts as well
    seen = [OtherRobot("r3", in_car=True, in_doorway=False)]
    assert not boarding_turn(waiting, [], "1", 1, int(now * S), P, seen).board


def test_a_robot_coming_out_gets_the_doorway_first() -> None:
    """Two robots meeting in a doorway: the one riding to this floor leaves before the waiting
    one moves in, whatever the room; the waiting one boards once it is out (released)."""
    now = 30.0
    waiting = lease("r2", 1.0, now)
    arriving = lease("r1", 2.0, now, stage="riding", frm="3", to="1")
    t = boarding_turn(waiting, [arriving], "1", 2, int(now * S), P)
    assert not t.board and "r1 coming out first" in t.reason
    leaving = lease("r1", 2.0, now, stage="exiting", frm="3", to="1")
    assert not boarding_turn(waiting, [leaving], "1", 2, int(now * S), P).board
    in_doorway = [OtherRobot("r1", in_car=False, in_doorway=True)]  # released, still in the doorway
    assert not boarding_turn(waiting, [], "1", 2, int(now * S), P, in_doorway).board
    assert boarding_turn(waiting, [], "1", 2, int(now * S), P).board


def test_a_robot_killed_mid_ride_frees_the_car_within_the_ttl() -> None:
    book = ClaimBook("r2", P)
    for t in range(0, 40, 2):  # r1 rides, renewing, then is SIGKILLed at 38 s
        book.hear(claim("r1", t * S, stage="riding", frm="3", to="5", since_ns=1), t * S)
    waiting = Lease("r2", "A", "1", "3", "waiting", 10 * S, 100 * S)
    blocked = boarding_turn(waiting, book.on_car("A", 45 * S), "1", 1, 45 * S, P)
    assert not blocked.board and "no room" in blocked.reason
    free_at = next(t for t in range(40, 80) if book.expire(t * S))
    assert free_at - 38 <= P.claim_ttl_s
    assert boarding_turn(waiting, book.on_car("A", free_at * S), "1", 1, free_at * S, P).board


def test_a_new_claim_waits_to_hear_the_others_and_the_queue_is_first_come_first_served() -> None:
    now = 100.0
    fresh = lease("r1", 99.0, now)
    assert not boarding_turn(fresh, [], "1", 1, int(now * S), P).board  # 1 s old: too new
    # fairness: r9 has waited since t=1 and keeps its place through car visits; r1 (t=50) and r5
    # (t=60) come after it whatever their ids, one boarding per visit of a one-robot car
    queue = {"r9": 1.0, "r1": 50.0, "r5": 60.0}
    boarded = []
    for _visit in range(3):
        leases = {r: lease(r, t, now) for r, t in queue.items()}
        for r, me in leases.items():
            if boarding_turn(
                me, [o for o in leases.values() if o is not me], "1", 1, int(now * S), P
            ).board:
                boarded.append(r)
        del queue[boarded[-1]]
    assert boarded == ["r9", "r1", "r5"]
