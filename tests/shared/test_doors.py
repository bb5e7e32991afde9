"""The latest report of each door: one not reported with the newest scans is out of view."""

from shared.doors import fresh_doors
from shared.msgs import DoorState, Header


def test_a_door_not_reported_for_half_a_second_is_out_of_view() -> None:
    doors = {
        eid: DoorState(header=Header(t, "", "r1"), elevator_id=eid, state="open")
        for eid, t in (("A", 10**9), ("B", 10**9 - 400_000_000), ("C", 10**9 - 600_000_000))
    }
    assert sorted(fresh_doors(doors)) == ["A", "B"] and fresh_doors({}) == {}
