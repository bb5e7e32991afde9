"""Lidar elevator-door state: the paper's equations (1)-(5), generalised (Sec. III.B, Fig. 3).

Method (Zhang et al., "Multi-floor elevator navigation for wheeled robots", III.B): the door's
two corners, known from the map, are brought into the laser frame. Then

    (1) theta1 = atan(y1 / x1),  theta2 = atan(y2 / x2)           angular range of the door
    (2) theta3 = theta2 + (pi/2 - acos((l^2 + d2^2 - d1^2) / (2 l d2)))   direction of the normal
    (3) v = |d2 cos(theta2 - theta3)|                             distance laser -> door line
    (4) gamma = share of rays i in [theta2, theta1] with  l_i cos(i - theta3) - v - 0.15 > 0
    (5) sigma = 1.2 w_robot / w_door;   open  <=>  gamma > sigma

Generalisations (all reduce to the paper's formulas when the robot faces the door squarely):

- any heading and any side: corners are ordered by angle (theta1 counter-clockwise of theta2)
  and each ray is projected on the door normal, ``cos(i - theta3)`` instead of ``|cos(i)|``, so
  the same code looks at the door from the hallway or out of the car;
- gamma is the fraction in [0, 1] of the *valid* rays (the paper's sum of sgn is 2*gamma - 1);
  rays with no return (dropouts, NaN, inf) are left out instead of being read as "beyond";
- ``gamma_weighting="width"`` weights each ray by its footprint on the door line
  (1 / cos^2(i - theta3)), so gamma is the open share of the door's *width* even when it is
  seen at a slant (the paper's ray count over-weights the near side);
- occlusion: rays that stop well short of the door line are a person (or anything) in front;
  returns *on* the door line that float between rays passing beyond it belong to something
  standing in the gap, not to a panel (panels are attached to the frame). If too much of the
  door is hidden that way and gamma does not already prove the door open, the answer is
  ``unknown``: a person in front of a closed door can never read as open;
- not in view (behind the laser, outside its field of view, too far, seen edge-on, too few
  returns) is ``unknown`` with a reason; ``Debouncer`` holds a label until k scans agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.building import Door
from shared.config import check_units, need

DOOR_THICKNESS_M = 0.15  # subtracted in eq. (4): door panel thickness and range noise [m]
TWO_PI = 2.0 * math.pi
OPENING_RISE = 0.05  # gamma rising this much per scan, twice: the door is sliding open
MIN_GAP_RUN = 3  # consecutive rays beyond the line that make a gap (not range noise)


@dataclass(frozen=True)
class DoorParams:
    robot_width_m: float = 0.5  # w_r of eq. (5) [m]
    door_thickness_m: float = DOOR_THICKNESS_M  # eq. (4) [m]
    short_margin_m: float = 0.25  # a ray ending this much before the door line is an occluder [m]
    panel_tolerance_m: float = (
        0.05  # returns farther than this off the panels' line: not a panel [m]
    )
    edge_margin_m: float = 0.05  # rays this close to a corner (along the door) are not used [m]
    max_range_m: float = 6.0  # doors farther than this are "not in view" [m]
    max_incidence_deg: float = 70.0  # door seen more edge-on than this: not in view
    min_rays: int = 5  # fewer rays on the door: not in view
    min_valid_fraction: float = 0.5  # share of door rays that must return something
    max_occluded_fraction: float = 0.3  # more hidden than this (and gamma <= sigma): unknown
    gamma_weighting: str = "rays"  # "rays" (the paper) or "width" (footprint-weighted)

    def __post_init__(self) -> None:
        check_units(self, "elevator_monitor door")
        need(
            self.robot_width_m > 0,
            "elevator_monitor door",
            "robot_width_m",
            self.robot_width_m,
            "use a positive width",
        )
        need(
            self.min_rays >= 1, "elevator_monitor door", "min_rays", self.min_rays, "use 1 or more"
        )
        need(
            self.gamma_weighting in ("rays", "width"),
            "elevator_monitor door",
            "gamma_weighting",
            self.gamma_weighting,
            "use rays or width",
        )
        for name in ("min_valid_fraction", "max_occluded_fraction"):
            v = getattr(self, name)
            need(0 <= v <= 1, "elevator_monitor door", name, v, "use a share in [0, 1]")


@dataclass(frozen=True)
class DoorGeometry:
    """Equations (1)-(3) for one door in one laser frame."""

    theta1: float  # [rad] angle of the counter-clockwise corner, eq. (1)
    theta2: float  # [rad] angle of the clockwise corner, eq. (1)
    theta3: float  # [rad] direction of the normal from the laser to the door line, eq. (2)
    v_m: float  # [m] perpendicular distance from the laser to the door line, eq. (3)
    d1_m: float  # [m] range to corner 1
    d2_m: float  # [m] range to corner 2
    width_m: float  # [m] l, the door width


@dataclass(frozen=True)
class DoorReading:
    """One scan's verdict on one door, before debouncing."""

    state: str  # "open" | "closed" | "unknown"
    gamma: float
    sigma: float
    reason: str = ""
    rays: int = 0  # rays in the door's angular range
    valid: int = 0  # of which returned something
    beyond: int = 0  # passed beyond the door line
    occluded: int = 0  # stopped short of the line, or floated in the gap
    gamma_visible: float = 0.0  # gamma among the rays not occluded
    geometry: DoorGeometry | None = None


def sigma_threshold(robot_width_m: float, door_width_m: float) -> float:
    """Eq. (5): sigma = 1.2 * w_r / w_d."""
    return 1.2 * robot_width_m / door_width_m


def door_geometry(p1: tuple[float, float], p2: tuple[float, float]) -> DoorGeometry:
    """Equations (1)-(3) from the two door corners in the laser frame (either order).

    The corners are ordered so that theta1 lies counter-clockwise of theta2, as in the paper,
    whichever side of the door the laser is on.
    """
    a1, a2 = math.atan2(p1[1], p1[0]), math.atan2(p2[1], p2[0])  # eq. (1), atan2 for any quadrant
    if _wrap(a1 - a2) < 0.0:
        p1, p2, a1, a2 = p2, p1, a2, a1
    d1, d2 = math.hypot(*p1), math.hypot(*p2)
    width = math.dist(p1, p2)
    cos_c2 = (width * width + d2 * d2 - d1 * d1) / (2.0 * width * d2)
    theta3 = _wrap(a2 + (math.pi / 2 - math.acos(max(-1.0, min(1.0, cos_c2)))))  # eq. (2)
    v = abs(d2 * math.cos(a2 - theta3))  # eq. (3)
    return DoorGeometry(a1, a2, theta3, v, d1, d2, width)


def door_in_laser(
    door: Door, laser_pose: tuple[float, float, float], edge_margin_m: float = 0.0
) -> tuple[tuple[float, float], tuple[float, float]]:
    """The door corners (left, right), moved ``edge_margin_m`` inwards, in the laser frame."""
    lx, ly, lyaw = laser_pose
    c, s = math.cos(lyaw), math.sin(lyaw)
    ax, ay = door.along
    out = []
    for (px, py), sign in ((door.left, 1.0), (door.right, -1.0)):
        px, py = px + sign * ax * edge_margin_m, py + sign * ay * edge_margin_m
        dx, dy = px - lx, py - ly
        out.append((c * dx + s * dy, -s * dx + c * dy))
    return out[0], out[1]


def laser_pose_in_map(
    robot_pose: tuple[float, float, float], mount: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Robot pose (map) composed with the laser mount (base): the laser pose in the map."""
    x, y, yaw = robot_pose
    mx, my, myaw = mount
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * mx - s * my, y + s * mx + c * my, _wrap(yaw + myaw))


def _out_of_sight(
    geo: DoorGeometry,
    p_left: tuple[float, float],
    p_right: tuple[float, float],
    params: DoorParams,
) -> str:
    """Why the door cannot be read from where the laser stands ('' when it can)."""
    if geo.v_m < 0.05:
        return "laser on the door line"
    centre = (0.5 * (p_left[0] + p_right[0]), 0.5 * (p_left[1] + p_right[1]))
    dist = math.hypot(*centre)
    if dist > params.max_range_m:
        return f"door {dist:.1f} m away (> {params.max_range_m:g} m)"
    incidence = abs(_wrap(math.atan2(centre[1], centre[0]) - geo.theta3))
    if incidence > math.radians(params.max_incidence_deg):
        return f"door seen edge-on ({math.degrees(incidence):.0f} deg)"
    return ""


def _door_ray_indices(
    n: int,
    angle_min: float,
    angle_increment: float,
    door: Door,
    laser_pose: tuple[float, float, float],
    edge_margin_m: float,
) -> tuple[np.ndarray, str]:
    """The rays between the corners moved in by ``edge_margin_m`` (door jambs excluded), or
    no rays and the reason why none can be used."""
    q_left, q_right = door_in_laser(door, laser_pose, edge_margin_m)
    b1, b2 = math.atan2(q_left[1], q_left[0]), math.atan2(q_right[1], q_right[0])
    if _wrap(b1 - b2) < 0.0:
        b1, b2 = b2, b1
    span = _wrap(b1 - b2) % TWO_PI
    start = (b2 - angle_min) % TWO_PI
    lo = math.ceil(start / angle_increment - 1e-9)
    hi = math.floor((start + span) / angle_increment + 1e-9)
    full_circle = n * angle_increment >= TWO_PI - 1.5 * angle_increment
    if hi < lo:
        return np.arange(0), "door narrower than one ray"
    if full_circle:
        return np.arange(lo, hi + 1) % n, ""
    if hi >= n:
        return np.arange(0), "door outside the laser's field of view"
    return np.arange(lo, hi + 1), ""


def _beyond_and_occluded(
    proj: np.ndarray, valid: np.ndarray, geo: DoorGeometry, params: DoorParams
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4)'s rays beyond the door line, and the rays hidden by something in front of the
    door or standing in its gap."""
    beyond = valid & (proj - geo.v_m - params.door_thickness_m > 0.0)  # eq. (4)
    short = valid & (proj < geo.v_m - params.short_margin_m)
    at_door = valid & ~beyond & ~short
    if at_door.any():  # a panel is flat: returns off the panels' line are something else
        line = float(np.median(proj[at_door]))
        at_door &= np.abs(proj - line) <= params.panel_tolerance_m
        short |= valid & ~beyond & ~at_door
    floating = np.zeros_like(at_door)
    if np.count_nonzero(beyond) >= 2 * MIN_GAP_RUN:
        # returns on the line between the gap's runs: not a panel
        edges = np.flatnonzero(np.diff(np.concatenate(([0], beyond.view(np.int8), [0]))))
        starts, ends = edges[0::2], edges[1::2]  # runs of beyond rays [start, end)
        long_runs = np.flatnonzero(ends - starts >= MIN_GAP_RUN)
        if len(long_runs) >= 2:
            floating[ends[long_runs[0]] : starts[long_runs[-1]]] = True
            floating &= at_door
    return beyond, short | floating


def read_door(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    door: Door,
    laser_pose: tuple[float, float, float],
    params: DoorParams,
) -> DoorReading:
    """One scan against one door: eqs. (1)-(5) plus the visibility and occlusion checks."""
    sigma = sigma_threshold(params.robot_width_m, door.width_m)
    p_left, p_right = door_in_laser(door, laser_pose)
    geo = door_geometry(p_left, p_right)

    def unknown(why: str, **kw) -> DoorReading:
        return DoorReading("unknown", 0.0, sigma, why, geometry=geo, **kw)

    why = _out_of_sight(geo, p_left, p_right, params)
    if why:
        return unknown(why)
    idx, why = _door_ray_indices(
        len(ranges), angle_min, angle_increment, door, laser_pose, params.edge_margin_m
    )
    if why:
        return unknown(why)
    if len(idx) < params.min_rays:
        return unknown(f"only {len(idx)} rays on the door", rays=len(idx))
    r = np.asarray(ranges, dtype=np.float64)[idx]
    cos_n = np.cos(angle_min + idx * angle_increment - geo.theta3)
    valid = np.isfinite(r) & (r >= range_min) & (r <= range_max)
    n_valid = int(valid.sum())
    if n_valid < params.min_rays or n_valid < params.min_valid_fraction * len(idx):
        return unknown(f"{n_valid} of {len(idx)} door rays returned", rays=len(idx), valid=n_valid)
    proj = np.where(valid, r * cos_n, 0.0)  # each ray projected on the door normal
    beyond, occluded = _beyond_and_occluded(proj, valid, geo, params)
    n_beyond = int(np.count_nonzero(beyond))
    if params.gamma_weighting == "width":
        w = 1.0 / np.maximum(cos_n * cos_n, 1e-6)
        wv = float(w[valid].sum())
        gamma = float(w[beyond].sum()) / wv
        occ = float(w[occluded].sum()) / wv
    else:
        gamma = n_beyond / n_valid
        occ = float(occluded.sum()) / n_valid
    # gamma over the rays that can see the door (a person in front hides some of the gap).
    gamma_visible = gamma / (1.0 - occ) if occ < 1.0 else 0.0
    counts = dict(
        rays=len(idx),
        valid=n_valid,
        beyond=n_beyond,
        occluded=int(occluded.sum()),
        geometry=geo,
        gamma_visible=gamma_visible,
    )
    if gamma > sigma or (occ <= params.max_occluded_fraction and gamma_visible > sigma):
        return DoorReading("open", gamma, sigma, **counts)
    if occ > params.max_occluded_fraction:
        return DoorReading("unknown", gamma, sigma, f"door {occ:.0%} occluded", **counts)
    return DoorReading("closed", gamma, sigma, **counts)


class Debouncer:
    """Holds a label until ``k`` consecutive raw labels agree on a new one."""

    def __init__(self, k: int, initial: str = "unknown") -> None:
        if k < 1:
            raise ValueError(f"debounce k must be >= 1, got {k}")
        self.k = k
        self.state = initial
        self._candidate = ""
        self._count = 0

    def update(self, raw: str, force: bool = False) -> str:
        """``force``: take ``raw`` at once (evidence stronger than k agreeing scans)."""
        if force:
            self.state, self._candidate, self._count = raw, "", 0
        elif raw == self.state:
            self._candidate, self._count = "", 0
        elif raw == self._candidate:
            self._count += 1
        else:
            self._candidate, self._count = raw, 1
        if self._count >= self.k:
            self.state, self._candidate, self._count = raw, "", 0
        return self.state


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class DoorReport:
    """What the monitor publishes for one scan (a DoorState without the header)."""

    elevator_id: str
    floor_id: str
    state: str
    gamma: float
    sigma: float
    reason: str
    raw: DoorReading | None = None


class DoorMonitor:
    """Picks the elevator to watch and debounces its door state, one report per scan.

    The elevator is the one the task planner names if it stops on the robot's floor, else the
    nearest stop on that floor within ``params.max_range_m`` of the laser. ``update_others``
    then reads every other door of the floor in range from the same scan (a robot waiting in a
    lobby sees which car came first). A door not reported in the previous scan starts afresh.
    """

    def __init__(
        self, stops: dict[str, dict[str, Door]], params: DoorParams, debounce_scans: int
    ) -> None:
        self.stops = stops  # elevator id -> floor id -> Door
        self.params = params
        self.k = debounce_scans
        self._debouncers: dict[tuple[str, str], Debouncer] = {}
        self._trend: dict[tuple[str, str], list[float]] = {}  # last two gamma_visible
        self._reported: set[tuple[str, str]] = set()  # doors reported for the current scan
        self._reported_before: set[tuple[str, str]] = set()  # ... and for the scan before

    def choose(self, floor_id: str, laser_xy: tuple[float, float], hint: str = "") -> str:
        if hint and floor_id in self.stops.get(hint, {}):
            return hint
        best, best_d = "", self.params.max_range_m
        for eid, by_floor in self.stops.items():
            door = by_floor.get(floor_id)
            if door is not None:
                d = math.dist(door.center, laser_xy)
                if d <= best_d:
                    best, best_d = eid, d
        return best

    def update(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        mount: tuple[float, float, float],
        pose: tuple[float, float, float] | None,
        floor_id: str,
        hint: str = "",
        pose_problem: str = "",
    ) -> DoorReport:
        """One scan. ``pose`` is the robot pose in ``floor_id``'s map (None: not localised)."""
        self._reported_before, self._reported = self._reported, set()
        if pose is None or pose_problem:
            eid = hint if hint in self.stops else ""
            return self._report(
                eid, floor_id, DoorReading("unknown", 0.0, 0.0, pose_problem or "no robot pose")
            )
        laser = laser_pose_in_map(pose, mount)
        eid = self.choose(floor_id, (laser[0], laser[1]), hint)
        if not eid:
            return DoorReport(
                "",
                floor_id,
                "unknown",
                0.0,
                0.0,
                f"no elevator door within {self.params.max_range_m:g} m on floor {floor_id!r}",
            )
        door = self.stops[eid][floor_id]
        reading = read_door(
            ranges, angle_min, angle_increment, range_min, range_max, door, laser, self.params
        )
        return self._report(eid, floor_id, reading)

    def update_others(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        mount: tuple[float, float, float],
        pose: tuple[float, float, float] | None,
        floor_id: str,
        watched: str,
    ) -> list[DoorReport]:
        """The same scan read against every other door of ``floor_id`` within range of the laser
        (call after ``update``; ``watched`` is the elevator it reported)."""
        if pose is None:
            return []
        laser = laser_pose_in_map(pose, mount)
        out = []
        for eid in sorted(self.stops):
            door = self.stops[eid].get(floor_id)
            if (
                eid == watched
                or door is None
                or math.dist(door.center, laser[:2]) > self.params.max_range_m
            ):
                continue
            reading = read_door(
                ranges, angle_min, angle_increment, range_min, range_max, door, laser, self.params
            )
            out.append(self._report(eid, floor_id, reading))
        return out

    def _report(self, eid: str, floor_id: str, reading: DoorReading) -> DoorReport:
        key = (eid, floor_id)
        if key not in self._reported_before:  # a door watched again: what we knew of it is stale
            self._debouncers.pop(key, None)
        self._reported.add(key)
        deb = self._debouncers.get((eid, floor_id))
        if deb is None:
            deb = self._debouncers[(eid, floor_id)] = Debouncer(self.k)
            self._trend[(eid, floor_id)] = [0.0, 0.0]
        # A door seen sliding open (gamma rising scan after scan) needs no further scans to agree.
        g2, g1 = self._trend[(eid, floor_id)]
        g0 = reading.gamma_visible if reading.state != "unknown" else 0.0
        opening = reading.state == "open" and g0 - g1 >= OPENING_RISE and g1 - g2 >= OPENING_RISE
        self._trend[(eid, floor_id)] = [g1, g0]
        state = deb.update(reading.state, force=opening)
        reason = reading.reason if state == "unknown" else ""
        if state == "unknown" and not reason:
            reason = f"settling ({reading.state} for < {self.k} scans)"
        return DoorReport(eid, floor_id, state, reading.gamma, reading.sigma, reason, reading)
