"""The latest DoorState of each elevator, as elevator_monitor reports them: one per door in
range per scan, the watched door first. A door not reported with the latest scans is out of
the lidar's range and no longer counts."""

from __future__ import annotations

from shared.msgs import DoorState

DOOR_STALE_NS = (
    500_000_000  # a door not reported for this long before the newest report is out of view
)


def fresh_doors(doors: dict[str, DoorState]) -> dict[str, DoorState]:
    """The doors (elevator id -> latest DoorState) reported within ``DOOR_STALE_NS`` of the
    newest."""
    if not doors:
        return {}
    newest = max(d.header.stamp_ns for d in doors.values())
    return {eid: d for eid, d in doors.items() if d.header.stamp_ns >= newest - DOOR_STALE_NS}
