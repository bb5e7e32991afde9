"""Scripted lidar episodes of an elevator door, for the bench and the tests.

A self-contained scene in a local frame (door line along x at y = 0, the car beyond it at
y > 0, a hallway wall opposite at y = -hall_depth), placed in the map by a random rigid
transform: hallway wall with the doorway, door jambs, door panels sliding open (centre- or
side-opening), car walls, people as leg pairs or body circles (in front of the door, in the
doorway, in the car), the robot outside (left of, right of, facing) or inside the car, at
several headings. Scans are ray cast exactly (``services.hw_bridge.raycast``) from the true
laser pose, with range noise and dropouts; the monitor is given a pose with localisation error.

Truth per scan: the door's opening fraction, its label (``closed`` at 0, ``open`` at 1,
``transition`` in between, ``unknown`` when the door is out of view) and the share of the
door's rays whose first hit is a person in front of the door or in the doorway (up to
``DOORWAY_DEPTH_M`` beyond the door line, where the panels slide).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.hw_bridge.raycast import cast_circles, cast_segments
from shared.building import Door
from shared.geometry import SE2

N_RAYS = 1081
ANGLE_MIN = -0.75 * math.pi  # a 270 deg scanner (Hokuyo UTM-30LX-like)
ANGLE_INC = 1.5 * math.pi / (N_RAYS - 1)
RANGE_MIN, RANGE_MAX = 0.05, 30.0
MOUNT = (0.20, 0.0, 0.0)  # laser in the base frame
DOORWAY_DEPTH_M = 0.3  # a person hit closer than this beyond the door line hides the door (truth)


@dataclass(frozen=True)
class ScanSample:
    ranges: np.ndarray  # float32 [m], inf = no return
    opening: float  # true door opening fraction 0..1
    label: str  # closed | open | transition | unknown
    occluded: float  # true share of the door rays whose first hit is a person


@dataclass
class DoorEpisode:
    name: str
    door: Door  # in the map frame
    pose_est: tuple[float, float, float]  # what localisation tells the monitor (map frame)
    scans: list[ScanSample] = field(default_factory=list)


def _opening_profile(rng: np.random.Generator, dt_s: float) -> np.ndarray:
    """closed -> opening -> open -> closing -> closed, one value per scan."""
    segs = [
        np.zeros(int(rng.uniform(1.0, 3.0) / dt_s)),
        np.linspace(0.0, 1.0, max(2, int(rng.uniform(0.8, 2.5) / dt_s)) + 1)[1:-1],
        np.ones(int(rng.uniform(2.0, 6.0) / dt_s)),
        np.linspace(1.0, 0.0, max(2, int(rng.uniform(0.8, 2.5) / dt_s)) + 1)[1:-1],
        np.zeros(int(rng.uniform(1.0, 3.0) / dt_s)),
    ]
    o = np.concatenate(segs)
    return 0.5 - 0.5 * np.cos(math.pi * o)  # eased motion, as real door operators


def _legs(
    rng: np.random.Generator, x: float, y: float
) -> tuple[list[tuple[float, float]], list[float]]:
    if rng.random() < 0.5:  # a leg pair, as a 2D lidar at 20-30 cm sees a person
        a = rng.uniform(0, math.pi)
        s = rng.uniform(0.12, 0.18)
        return [
            (x + s * math.cos(a), y + s * math.sin(a)),
            (x - s * math.cos(a), y - s * math.sin(a)),
        ], [0.06, 0.06]
    return [(x, y)], [float(rng.uniform(0.18, 0.25))]  # a body (or a bag, a trolley)


@dataclass(frozen=True)
class _Car:
    """A car and its doorway in the scene's local frame [m]."""

    w: float  # door width
    cw: float  # car width
    cd: float  # car depth
    hall: float  # hallway depth
    jamb: float
    centre_opening: bool
    side: float  # which way a side-opening door slides (+1 / -1)

    def walls(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        w, cw, cd, hall, jamb = self.w, self.cw, self.cd, self.hall, self.jamb
        return [
            ((-8.0, 0.0), (-w / 2, 0.0)),
            ((w / 2, 0.0), (8.0, 0.0)),  # hallway wall with the doorway
            ((-w / 2, 0.0), (-w / 2, jamb)),
            ((w / 2, 0.0), (w / 2, jamb)),  # jambs
            ((-cw / 2, jamb), (-w / 2, jamb)),
            ((w / 2, jamb), (cw / 2, jamb)),  # car front wall
            ((-cw / 2, jamb), (-cw / 2, jamb + cd)),
            ((cw / 2, jamb), (cw / 2, jamb + cd)),  # car sides
            ((-cw / 2, jamb + cd), (cw / 2, jamb + cd)),  # car back wall
            ((-8.0, -hall), (8.0, -hall)),  # opposite hallway wall
        ]

    def panels(self, opening: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """The door panels at ``opening`` (0 closed .. 1 open), 5 cm behind the door line."""
        w = self.w
        gap = w * float(opening)
        if self.centre_opening:
            half = (w - gap) / 2
            if half > 1e-3:
                return [
                    ((-w / 2, 0.05), (-w / 2 + half, 0.05)),
                    ((w / 2 - half, 0.05), (w / 2, 0.05)),
                ]
            return []
        if w - gap > 1e-3:
            if self.side > 0:
                return [((-w / 2, 0.05), (w / 2 - gap, 0.05))]
            return [((-w / 2 + gap, 0.05), (w / 2, 0.05))]
        return []


def _car(rng: np.random.Generator) -> _Car:
    w = float(rng.uniform(0.9, 1.6))
    cw, cd = w + float(rng.uniform(0.4, 1.0)), float(rng.uniform(1.4, 2.4))
    hall = float(rng.uniform(2.2, 4.0))
    centre_opening = bool(rng.random() < 0.6)
    side = 1.0 if rng.random() < 0.5 else -1.0
    return _Car(w, cw, cd, hall, 0.15, centre_opening, side)


def _robot_pose(rng: np.random.Generator, scenario: str, car: _Car) -> tuple[float, float, float]:
    """The robot's true pose in the local frame: in the car facing out, or in the hallway."""
    if scenario.startswith("inside"):
        rx = float(rng.uniform(-0.3, 0.3) * car.cw)
        ry = float(car.jamb + rng.uniform(0.6, 0.85) * car.cd)
        face = -math.pi / 2 + float(rng.uniform(-0.6, 0.6))
    else:
        rx = float(rng.uniform(-1.6, 1.6))
        ry = float(-rng.uniform(0.8, min(2.6, car.hall - 0.4)))
        face = math.atan2(-ry, -rx) + float(rng.uniform(-0.7, 0.7))  # roughly at the door
    if scenario == "not_in_view":
        face = math.atan2(-ry, -rx) + math.pi + float(rng.uniform(-0.5, 0.5))  # door behind
    return rx, ry, face


def _people(
    rng: np.random.Generator, scenario: str, car: _Car, rx: float, ry: float
) -> tuple[list[tuple[float, float]], list[float], list[int]]:
    """People (circle centres, radii) and the indices of those only there while fully open."""
    inside = scenario.startswith("inside")
    w, cw, cd, jamb = car.w, car.cw, car.cd, car.jamb
    people: list[tuple[float, float]] = []
    radii: list[float] = []
    doorway: list[int] = []
    if scenario in ("outside_person_front", "inside_person_front"):
        for _ in range(int(rng.integers(1, 3))):
            t = float(rng.uniform(0.35, 0.75))
            px = rx + t * (float(rng.uniform(-w / 2, w / 2)) - rx)
            py = ry + t * (0.0 - ry)
            if inside:
                py = min(py, ry - 0.35)
            c, r = _legs(rng, px, py)
            people += c
            radii += r
    if scenario == "outside_person_doorway":
        c, r = _legs(rng, float(rng.uniform(-w / 3, w / 3)), float(rng.uniform(0.05, 0.35)))
        doorway = list(range(len(people), len(people) + len(c)))
        people += c
        radii += r
    if not inside and rng.random() < 0.5:  # somebody in the car
        c, r = _legs(
            rng, float(rng.uniform(-cw / 3, cw / 3)), float(jamb + rng.uniform(0.4, cd - 0.3))
        )
        people += c
        radii += r
    return people, radii, doorway


def _door_rays(laser: SE2, door: Door, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which rays look at the door (true pose, real corners), and each ray's range to
    ``DOORWAY_DEPTH_M`` beyond the door line: for the occlusion truth."""
    lx, ly, yaw = laser.x, laser.y, laser.yaw

    def bearing(p: tuple[float, float]) -> float:  # of a map point, in the laser frame
        x_l = math.cos(yaw) * (p[0] - lx) + math.sin(yaw) * (p[1] - ly)
        y_l = -math.sin(yaw) * (p[0] - lx) + math.cos(yaw) * (p[1] - ly)
        return math.atan2(y_l, x_l)

    a1, a2 = bearing(door.left), bearing(door.right)
    lo, hi = (a2, a1) if ((a1 - a2 + math.pi) % (2 * math.pi) - math.pi) > 0 else (a1, a2)
    rel = (ANGLE_MIN + ANGLE_INC * np.arange(N_RAYS) - lo) % (2 * math.pi)
    on_door = rel <= ((hi - lo) % (2 * math.pi))
    nx, ny = door.inward_normal
    dist_line = abs((lx - door.left[0]) * nx + (ly - door.left[1]) * ny)
    cos_n = np.abs(np.cos(angles - math.atan2(ny, nx)))
    return on_door, (dist_line + DOORWAY_DEPTH_M) / np.maximum(cos_n, 1e-6)


def _label(scenario: str, opening: float) -> str:
    if scenario == "not_in_view":
        return "unknown"
    return "closed" if opening <= 0.0 else "open" if opening >= 1.0 else "transition"


def make_episode(rng: np.random.Generator, scenario: str, dt_s: float = 0.1) -> DoorEpisode:
    """One episode. ``scenario``: outside, outside_person_front, outside_person_doorway,
    inside, inside_person_front, not_in_view."""
    car = _car(rng)
    rx, ry, face = _robot_pose(rng, scenario, car)
    people, radii, doorway = _people(rng, scenario, car, rx, ry)
    # Place everything in the map with a random rigid transform.
    T = SE2(
        float(rng.uniform(-20, 20)),
        float(rng.uniform(-20, 20)),
        float(rng.uniform(-math.pi, math.pi)),
    )
    door = Door(*(tuple(T.apply(np.array((x, 0.0), float))) for x in (-car.w / 2, car.w / 2)))
    rxm, rym, ryaw = T.apply_pose(rx, ry, face)
    laser = SE2(rxm, rym, ryaw) @ SE2(*MOUNT)
    pose_est = (
        rxm + float(rng.normal(0, 0.03)),
        rym + float(rng.normal(0, 0.03)),
        ryaw + float(rng.normal(0, 0.01)),
    )
    seg_static = T.apply(np.array(car.walls(), float))
    people_m = T.apply(np.array(people, float).reshape(-1, 2))
    radii_a = np.array(radii, float)
    noise_m = float(rng.uniform(0.005, 0.03))
    dropout = float(rng.uniform(0.0, 0.05))
    angles = laser.yaw + ANGLE_MIN + ANGLE_INC * np.arange(N_RAYS)
    on_door, r_doorway = _door_rays(laser, door, angles)
    ep = DoorEpisode(scenario, door, pose_est)
    for o in _opening_profile(rng, dt_s):
        panels = car.panels(o)
        segs = (
            np.concatenate([seg_static, T.apply(np.array(panels, float).reshape(-1, 2, 2))])
            if panels
            else seg_static
        )
        r_seg = cast_segments(segs, laser.x, laser.y, angles, RANGE_MAX)
        keep = np.ones(len(radii_a), bool)
        if doorway and o < 1.0:
            keep[doorway] = False
        r_ppl, _ = (
            cast_circles(people_m[keep], radii_a[keep], laser.x, laser.y, angles, RANGE_MAX)
            if keep.any()
            else (np.full(N_RAYS, np.inf), None)
        )
        r = np.minimum(r_seg, r_ppl)
        hit_person = (r_ppl < r_seg) & (r_ppl < r_doorway)
        occ = float(hit_person[on_door].mean()) if on_door.any() else 0.0
        r = r + rng.normal(0.0, noise_m, N_RAYS)
        r[rng.random(N_RAYS) < dropout] = np.inf
        r[r > RANGE_MAX] = np.inf
        ep.scans.append(ScanSample(r.astype(np.float32), float(o), _label(scenario, o), occ))
    return ep


SCENARIOS = (
    "outside",
    "outside_person_front",
    "outside_person_doorway",
    "inside",
    "inside_person_front",
    "not_in_view",
)
WEIGHTS = (0.30, 0.20, 0.12, 0.18, 0.12, 0.08)


def episodes(rng: np.random.Generator, n: int, dt_s: float = 0.1) -> list[DoorEpisode]:
    """``n`` episodes over the scenarios (weights ``WEIGHTS``)."""
    names = rng.choice(len(SCENARIOS), size=n, p=np.array(WEIGHTS) / sum(WEIGHTS))
    return [make_episode(rng, SCENARIOS[i], dt_s) for i in names]
