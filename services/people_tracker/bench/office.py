"""people tracking on the generated office building (``liftnav bench people --building generated``).

The GDC bench stands the robot in open spots; a mission drives past the structure that makes
leg detectors lie: corridor walls seen at grazing angles, doorway jambs, desks and cabinets,
bins and plant pots, the elevator door panels and car walls. This scenario:

- generates the 2-floor office building (``generate_building(..., floors=2, seed)``, the one
  ``liftnav demo`` uses) in a temporary directory;
- drives the robot (kinematically, 0.7 m/s) along the corridor centre line from its west end
  to its east end, stopping ``--stop-s`` in front of each elevator facing its doors, with both
  cars called to the floor so the doors open and close while the robot looks;
- puts ``--people`` pedestrians on the floor, starting within ``--spawn-radius-m`` of the route;
- gives the pipeline the pose a localizer would: the truth plus a slowly varying error
  (Gauss-Markov, ``--pose-noise-m`` / ``--pose-noise-rad`` std, 3 s correlation), so the
  static-map filter sees the map as AMCL aligns it.

Evaluation at scan rate as in the GDC bench (CLEAR-MOT on people within 5 m in the lidar's
view, tracks outside the lidar's view not evaluated), plus what a mission feels:

- ``false_tracks_per_min``: distinct published track ids that never came within 0.5 m of any
  person on the floor (required or not), per simulated minute;
- ``false_track_s_per_min``: seconds of published false tracks per minute (two false tracks
  for 3 s each count 6 s);
- ``max_track_id``: how many tracks were ever made.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shared.geometry import SE2

ROBOT = "r1"
SPEED_MPS = 0.7


@dataclass
class Frame:
    """One scan period of a recorded run (sensor data, truth, what the evaluation needs)."""

    t_s: float
    truth_pose: tuple[float, float, float]
    est_pose: tuple[float, float, float]
    scan: object
    camera: tuple | None  # (stamp_ns, points, mount SE2, half_fov) of a frame through YOLO
    truth: list[tuple[int, float, float]]
    vis: np.ndarray  # lidar visibility of each truth person (bool)
    door_segs: np.ndarray
    lidar: tuple[float, float, float]


@dataclass
class Recording:
    building: object
    floor_id: str
    caster: object
    frames: list[Frame] = field(default_factory=list)
    duration_s: float = 0.0


def route(building, floor_id: str) -> list[tuple[float, float, float, float]]:
    """Corridor route: (x, y, yaw, stop_s) waypoints in the floor frame (stop_s filled in later)."""
    f = building.floor(floor_id)
    w = np.array(f.features["corridor_w_end"])
    e = np.array(f.features["corridor_e_end"])
    u = (e - w) / np.linalg.norm(e - w)
    a, b = w + 1.2 * u, e - 1.2 * u
    heading = math.atan2(u[1], u[0])
    stops = []
    for name, (x, y, yaw) in f.locations.items():
        if name.startswith("elevator_") and name.endswith("_front"):
            s = float(np.dot(np.array([x, y]) - a, u))
            stops.append((s, x, y, yaw))
    pts = [(float(a[0]), float(a[1]), heading, 0.0)]
    for _, x, y, yaw in sorted(stops):
        pts.append((x, y, yaw, 1.0))
    pts.append((float(b[0]), float(b[1]), heading, 0.0))
    return pts


def _poses(wps: list[tuple[float, float, float, float]], stop_s: float, dt_s: float):
    """Robot poses every ``dt_s`` along the waypoints (drive, turn to face, stand, turn back)."""
    x, y, yaw = wps[0][:3]
    for tx, ty, tyaw, stop in wps[1:]:
        d = math.hypot(tx - x, ty - y)
        h = math.atan2(ty - y, tx - x) if d > 1e-6 else yaw
        for k in range(1, int(d / (SPEED_MPS * dt_s)) + 1):
            f = k * SPEED_MPS * dt_s / d
            yield x + f * (tx - x), y + f * (ty - y), h
        x, y, yaw = tx, ty, h
        if stop:
            turn = math.remainder(tyaw - yaw, 2 * math.pi)
            n = max(int(abs(turn) / (1.0 * dt_s)), 1)
            for k in range(1, n + 1):
                yield x, y, yaw + turn * k / n
            for _ in range(int(stop_s / dt_s)):
                yield x, y, tyaw
            yaw = tyaw


def generated_building(out_dir: str | Path, seed: int) -> Path:
    """The 2-floor office building ``liftnav demo`` uses, written under ``out_dir``."""
    from services.hw_bridge.generator import generate_building

    return generate_building(Path(out_dir) / "building", floors=2, seed=seed)


def _office_world(args, b, fid: str, people: int, run: int, camera: bool):
    """The simulated world of one run: the robot at the route's start, ``people`` around it."""
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_config import SimConfig
    from services.people_tracker.bench.run import _place_people

    base = SimConfig()
    sim = replace(
        base,
        seed=args.seed + run,
        people=replace(base.people, elevator_fraction=0.0, pause_s=(1.0, 6.0)),
        camera=replace(base.camera, enabled=camera),
    )
    rng = np.random.default_rng(args.seed + run)
    world = World(b, sim, rng)
    wps = route(b, fid)
    x0, y0, yaw0 = wps[0][:3]
    world.add_robot(ROBOT, pose=(fid, x0, y0, yaw0))
    world.spawn_people({fid: people})
    _place_people(world, fid, (x0, y0), args.spawn_radius_m, rng)
    return world, wps


def _call_cars(world, fid: str, k: int) -> None:
    """Keep the cars coming: doors open and close near the robot."""
    for eid, car in world.cars.items():
        if fid in car.heights:
            world.press_hall(eid, fid, 1 if k % 2 == 0 else -1)


def _camera_points(world, detector, cfg):
    """The people YOLO finds in the robot's camera frame, as ``PeoplePipeline.on_camera``
    takes them; None without a frame."""
    from services.people_tracker.core_yolo import frame_points

    frame = world.rgbd(ROBOT)
    if frame is None:
        return None
    pts, half_fov = frame_points(
        detector, frame, cfg.camera_core_fraction, cfg.camera_body_offset_m
    )
    return (frame.header.stamp_ns, pts, SE2(*frame.mount.as_tuple()), half_fov)


def record(args, building_path: str | Path, people: int, run: int, detector, cfg, log) -> Recording:
    """Simulate one corridor run and keep everything the pipeline and the evaluation need."""
    from services.people_tracker.bench.run import _in_view_lidar
    from shared.building import load_building

    b = load_building(building_path)
    fid = args.floor if args.floor in b.floors else b.reference_floor
    world, wps = _office_world(args, b, fid, people, run, detector is not None)
    lc, cc = world.cfg.lidar, world.cfg.camera
    scan_dt = 1.0 / lc.rate_hz
    cam_dt = 1.0 / min(cc.rate_hz, args.camera_hz)
    err_rng = np.random.default_rng(10_000 + args.seed + run)  # localization error: its own stream
    err = np.zeros(3)
    sd = np.array([args.pose_noise_m, args.pose_noise_m, args.pose_noise_rad])
    a = math.exp(-scan_dt / 3.0)
    rec = Recording(b, fid, world.floors[fid].caster)
    next_cam_t = world.t_s
    t0 = world.t_s
    max_s = getattr(args, "office_duration_s", None) or math.inf
    for k, (x, y, yaw) in enumerate(_poses(wps, args.stop_s, scan_dt)):
        if world.t_s - t0 >= max_s:
            break
        if k % int(10 / scan_dt) == 0:
            _call_cars(world, fid, k)
        st = world.robot_state(ROBOT)
        st.x, st.y, st.yaw = x, y, yaw
        world.step(scan_dt / 2)
        world.step(scan_dt / 2)
        st.x, st.y, st.yaw = x, y, yaw
        err = a * err + math.sqrt(1 - a * a) * sd * err_rng.standard_normal(3)
        walkers = world.crowd.on_floor(fid)
        cam = None
        if detector is not None and world.t_s >= next_cam_t - 1e-9:
            next_cam_t += cam_dt
            cam = _camera_points(world, detector, cfg)
        scan = world.scan(ROBOT)
        c, s = math.cos(yaw), math.sin(yaw)
        lidar = (
            x + c * lc.mount[0] - s * lc.mount[1],
            y + s * lc.mount[0] + c * lc.mount[1],
            yaw + lc.mount[2],
        )
        vis = _in_view_lidar(world, fid, lidar, scan, walkers)
        rec.frames.append(
            Frame(
                world.t_s,
                (x, y, yaw),
                (x + err[0], y + err[1], yaw + err[2]),
                scan,
                cam,
                [(p.id, p.x, p.y) for p in walkers],
                vis,
                world.door_segments(fid).copy(),
                lidar,
            )
        )
    rec.duration_s = world.t_s - t0
    log(
        f"recorded {people} people run {run + 1}: {rec.duration_s:.0f} s simulated, "
        f"{len(rec.frames)} scans"
    )
    return rec


def _in_fov(rec: Recording, fr: Frame, xy: np.ndarray) -> np.ndarray:
    from services.hw_bridge.raycast import cast_segments

    if len(xy) == 0:
        return np.zeros(0, bool)
    ox, oy, oyaw = fr.lidar
    d = np.hypot(xy[:, 0] - ox, xy[:, 1] - oy)
    ang = np.arctan2(xy[:, 1] - oy, xy[:, 0] - ox)
    rel = (ang - oyaw + np.pi) % (2 * np.pi) - np.pi
    sc = fr.scan
    lo, hi = sc.angle_min, sc.angle_min + sc.angle_increment * (len(sc.ranges) - 1)
    r = rec.caster.cast(ox, oy, ang, 40.0)
    if len(fr.door_segs):
        r = np.minimum(r, cast_segments(fr.door_segs, ox, oy, ang, 40.0))
    return (rel >= lo) & (rel <= hi) & (r >= d - 0.3)


def evaluate(recs: list[Recording], cfg) -> dict:
    """Replay recordings through a fresh ``PeoplePipeline`` each; CLEAR-MOT and false tracks."""
    from services.people_tracker.bench.metrics import ClearMot
    from services.people_tracker.core_pipeline import PeoplePipeline
    from shared.msgs import Header, Pose2D, PoseEstimate

    mot = ClearMot(0.5)
    false_ids = 0
    false_scans = 0
    max_id = 0
    minutes = 0.0
    dt_s = 0.05
    for rec in recs:
        pipe = PeoplePipeline(cfg, rec.building)
        fid = rec.floor_id
        good: set[int] = set()
        published: set[int] = set()
        seen_false: dict[int, int] = {}
        for fr in rec.frames:
            stamp = fr.scan.header.stamp_ns
            pipe.on_pose(
                PoseEstimate(
                    header=Header(stamp, f"{fid}/map", ROBOT),
                    floor_id=fid,
                    pose=Pose2D(*fr.est_pose),
                    converged=True,
                )
            )
            if fr.camera is not None:
                pipe.on_camera(*fr.camera)
            tracks = pipe.on_scan(fr.scan)
            if tracks is None:
                continue
            txy = np.array([[x, y] for _, x, y in fr.truth]).reshape(-1, 2)
            for t in tracks:
                published.add(t.id)
                max_id = max(max_id, t.id)
                if len(txy) and np.min(np.hypot(txy[:, 0] - t.x, txy[:, 1] - t.y)) <= 0.5:
                    good.add(t.id)
                else:
                    seen_false[t.id] = seen_false.get(t.id, 0) + 1
            x, y, _ = fr.truth_pose
            d = np.hypot(txy[:, 0] - x, txy[:, 1] - y) if len(txy) else np.zeros(0)
            need = {
                pid: (px, py)
                for (pid, px, py), v, dd in zip(fr.truth, fr.vis, d, strict=True)
                if v and dd <= 5.0
            }
            care = [(px, py) for (pid, px, py) in fr.truth if pid not in need]
            near = [t for t in tracks if math.hypot(t.x - x, t.y - y) <= 5.5]
            seen = _in_fov(rec, fr, np.array([[t.x, t.y] for t in near]).reshape(-1, 2))
            mot.frame(need, {t.id: (t.x, t.y) for t, v in zip(near, seen, strict=True) if v}, care)
        bad = published - good
        false_ids += len(bad)
        false_scans += sum(n for i, n in seen_false.items() if i in bad)
        minutes += rec.duration_s / 60.0
    m = mot.summary()
    return {
        "mota": m["mota"],
        "motp_m": m["motp_m"],
        "id_switches": m["id_switches"],
        "recall_5m": m["recall"],
        "precision": m["precision"],
        "gt_5m": m["gt"],
        "misses_5m": m["misses"],
        "false_positives_5m": m["false_positives"],
        "false_tracks_per_min": round(false_ids / max(minutes, 1e-9), 2),
        "false_track_s_per_min": round(false_scans * dt_s / max(minutes, 1e-9), 2),
        "max_track_id": max_id,
        "minutes": round(minutes, 2),
    }


def run_office(args, cfg, detector, log) -> dict:
    """Both crowd sizes on a freshly generated building (in a temporary directory): one result
    block per size."""
    with tempfile.TemporaryDirectory(prefix="liftnav-bench-people-") as tmp:
        path = generated_building(tmp, args.office_seed)
        log(f"generated the 2-floor office building (seed {args.office_seed}) in {path.parent}")
        return _run_office(args, cfg, detector, log, path)


def _run_office(args, cfg, detector, log, path: Path) -> dict:
    out: dict = {
        "building": "generated",
        "building_seed": args.office_seed,
        "floor": args.floor,
        "pose_noise": {"xy_m": args.pose_noise_m, "yaw_rad": args.pose_noise_rad},
    }
    for n in args.office_people:
        recs = [record(args, path, n, run, detector, cfg, log) for run in range(args.runs)]
        res = evaluate(recs, cfg)
        log(f"{n} people: {res}")
        out[f"people_{n}"] = res
    return out
