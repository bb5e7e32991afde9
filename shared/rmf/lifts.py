"""RMF lifts -> liftnav elevators: one stop per level in ``level_doors``, the landing door's two
corners in that level's frame (``shared.rmf.frames.cabin_door``), the shaft each level's map
draws, and the warnings for what liftnav models differently (one door per stop, cars centred
on their door, one car size, centre-opening doors, lifts sharing a shaft)."""

from __future__ import annotations

from dataclasses import dataclass

from shared.building import Door
from shared.geometry import SE2
from shared.rmf import frames
from shared.rmf.frames import GAP_M, LevelFit, Warnings
from shared.rmf.model import Lift, RmfBuilding
from shared.rmf.raster import Shaft


@dataclass(frozen=True)
class Stop:
    door: Door  # in the level's frame
    cabin: frames.CabinDoor


def _door_names(lift: Lift, level: str, names: list[str], warns: Warnings) -> list[str]:
    where = f"lifts.{lift.name}.level_doors.{level}"
    for n in names:
        if n not in lift.doors:
            warns.add(
                where,
                f"door {n!r} is not one of the lift's doors",
                f"use one of: {', '.join(lift.doors) or '(none)'}",
            )
    known = [n for n in names if n in lift.doors]
    if len(known) > 1:
        warns.add(
            where,
            f"{len(known)} doors serve this level: liftnav has one door per stop, "
            f"took {known[0]!r}",
            "keep one door per level",
        )
    return known


def lift_stops(
    rmf: RmfBuilding,
    scales: dict[str, float],
    fits: dict[str, LevelFit],
    lift: Lift,
    warns: Warnings,
) -> tuple[dict[str, Stop], dict[str, Shaft]]:
    """The lift's stop and shaft on every level its doors serve (level name -> ...)."""
    pose = frames.cabin_pose(rmf, scales, lift)
    stops: dict[str, Stop] = {}
    shafts: dict[str, Shaft] = {}
    for level, names in lift.level_doors.items():
        where = f"lifts.{lift.name}.level_doors.{level}"
        if level not in rmf.levels:
            warns.add(
                where,
                f"unknown level {level!r}: stop left out",
                f"use one of: {', '.join(rmf.levels)}",
            )
            continue
        known = _door_names(lift, level, names, warns)
        if not known:
            continue
        t = frames.level_from_lift_frame(fits, lift, level)
        if t is None:
            t = SE2()
            warns.add(
                where,
                f"lift door on level {level}, which has no transform to "
                f"{lift.reference_level} (no shared fiducials): its corners assume the level "
                f"is drawn in {lift.reference_level}'s frame",
                "add fiducials shared with the reference level",
            )
        cd = frames.cabin_door(lift, lift.doors[known[0]])
        door = frames.stop_door(t @ pose, cd)
        if not 0.5 <= door.width_m <= 5.0:
            warns.add(
                f"lifts.{lift.name}.doors.{cd.name}.width",
                f"door {door.width_m:.2f} m wide: stop on {level} left out",
                "give the door width in metres (0.5-5)",
            )
            continue
        stops[level] = Stop(door, cd)
        shafts[level] = Shaft(t @ pose, lift.width_m / 2 + GAP_M, lift.depth_m / 2 + GAP_M)
    return stops, shafts


def lift_warnings(lift: Lift, stops: dict[str, Stop], warns: Warnings) -> None:
    """What liftnav models differently from the file, once per lift door."""
    where = f"lifts.{lift.name}"
    if not lift.plugins:
        warns.add(
            f"{where}.plugins",
            "false (Open-RMF simulates no controller for it): imported as a working elevator",
            "remove the lift if robots must not use it",
        )
    seen: set[str] = set()
    for s in stops.values():
        cd = s.cabin
        if cd.name in seen:
            continue
        seen.add(cd.name)
        door, w = lift.doors[cd.name], f"{where}.doors.{cd.name}"
        if abs(cd.offset_m) > 0.05:
            warns.add(
                w,
                f"{cd.offset_m:+.2f} m off the middle of the cabin's {cd.side} side: "
                "liftnav centres the car on the door",
                "centre the door on its side",
            )
        if frames.door_axis_mismatch(cd, door):
            warns.add(
                f"{w}.motion_axis_orientation",
                f"{door.motion_axis_rad:.2f} rad does not "
                f"run along the cabin's {cd.side} side: the door is taken along that side",
                "set it to 0 (front/back door) or 1.5708 (left/right door)",
            )
        if door.door_type != 2:
            warns.add(
                f"{w}.door_type",
                f"{door.door_type} (not double sliding): simulated as two centre-opening panels",
                "ignore unless the door opens differently",
            )
    sizes = {(round(s.cabin.car_width_m, 3), round(s.cabin.car_depth_m, 3)) for s in stops.values()}
    if len(sizes) > 1:
        first = next(iter(stops.values())).cabin
        warns.add(
            f"{where}.doors",
            f"doors on perpendicular sides of the cabin: car size taken "
            f"from door {first.name!r} ({first.car_width_m} x {first.car_depth_m} m)",
            "liftnav cars have one width and depth",
        )


def shared_shafts(shafts: dict[str, dict[str, Shaft]], warns: Warnings) -> None:
    """A warning for every two lifts whose cabins overlap on a level they both serve."""
    names = sorted(shafts)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            for level in sorted(set(shafts[a]) & set(shafts[b])):
                sa, sb = shafts[a][level].corners(), shafts[b][level].corners()
                if frames.rectangles_overlap(sa, sb):
                    warns.add(
                        f"lifts.{a}",
                        f"its shaft overlaps lift {b}'s on level {level}: two "
                        "lifts in one shaft are simulated as two cars side by side",
                        "give each lift its own shaft, or remove one",
                    )
                    break
