"""people tracking against the simulator's truth: CLEAR-MOT, recalls, tracker and YOLO timings.

``--building generated`` runs the corridor drive on a generated office building instead, with 2
and 10 people and a localizer's pose error, and adds false tracks per minute (``bench_office.py``).

Runs the hw_bridge World in-process (GDC floor, ``--people`` pedestrians placed within
``--spawn-radius-m`` of the robot, which stands at a different place each run and turns slowly
so the camera sweeps). Every scan goes through the same ``PeoplePipeline`` as the node, and
``--camera-hz`` frames a second (5 of the simulator's 10 by default: the node, too, skips what
its detector cannot keep up with) through YOLOv3-tiny; the robot pose given to the pipeline
is the true one (this bench measures tracking, not localization). Evaluated at scan rate:

- ``mota``, ``motp_m``, ``id_switches``, ``recall_5m``, ``precision``: CLEAR-MOT on the people
  within 5 m of the robot in the lidar's view (at least 3 beams reach one of their legs before
  a wall, door or another person), match threshold 0.5 m; tracks on people that are not
  required (farther, hidden) are not false positives, and tracks outside the lidar's field of
  view or behind walls (coasting on someone the robot cannot see) are not evaluated.
- ``camera_recall_6m``: raw camera detections vs people within 6 m in the camera's view (3+ of
  200 column rays reach their body, radius 0.25 m, first).
- ``legs_recall_8m``: raw leg detections vs people within 8 m in the lidar's view.
- ``tracker_ms``: median of one tracker update with 20 tracks and 20 detections.
- ``yolo_ms_320``, ``yolo_ms_416``: median wall time of one detection (letterbox, network,
  decoding, NMS) on a simulator frame with ``torch.set_num_threads(2)``; ``yolo_cpu_ms_*`` the
  CPU time of both threads and ``load_avg_1m`` the machine's load meanwhile (on a shared
  machine the wall time says more about the neighbours than about the network);
  ``yolo_ms_416_1thread`` the same with one thread, for comparison.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from services.people_tracker.bench.metrics import ClearMot, Recall
from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.core_pipeline import PeoplePipeline
from services.people_tracker.core_tracker import Detection, PeopleTracker, TrackerParams
from shared.config import load_config
from shared.geometry import SE2
from shared.msgs import Header, Pose2D, PoseEstimate

REPO = Path(__file__).resolve().parents[3]
DEFAULT_BUILDING = REPO / "data" / "gdc" / "building.yaml"
ROBOT = "r1"
SPOTS = ("elevator_east_front", "200", "302", "elevator_south_front", "100", "300")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--building",
        default=str(DEFAULT_BUILDING),
        help="building.yaml (default: the GDC data), or 'generated': the corridor run on a "
        "generated office building (bench_office.py)",
    )
    p.add_argument("--floor", default="2", help="floor to run on")
    p.add_argument("--people", type=int, default=10, help="people on the floor")
    p.add_argument(
        "--spawn-radius-m", type=float, default=8.0, help="people start within this of the robot"
    )
    p.add_argument(
        "--runs",
        type=int,
        help="simulated runs (robot at a different place each; default 3, generated: 1 per "
        "crowd size)",
    )
    p.add_argument("--duration-s", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--camera-hz",
        type=float,
        default=5.0,
        help="frames run through YOLO per second (the node skips the rest)",
    )
    p.add_argument("--turn-rps", type=float, default=0.25, help="robot turn rate while standing")
    p.add_argument(
        "--config", help="people_tracker params YAML (default: deploy/params/people_tracker.yaml)"
    )
    p.add_argument("--no-camera", action="store_true", help="legs only")
    p.add_argument(
        "--yolo-input-size",
        type=int,
        choices=(320, 416),
        help="detector input for the runs (default: the config's)",
    )
    p.add_argument(
        "--office-people",
        type=lambda v: [int(x) for x in v.split(",")],
        default=[2, 10],
        help="generated building: people on the floor, one run set per count (default 2,10)",
    )
    p.add_argument(
        "--office-seed",
        type=int,
        default=1,
        help="generated building: generator seed (liftnav demo's default 1)",
    )
    p.add_argument(
        "--pose-noise-m",
        type=float,
        default=0.05,
        help="generated building: localizer position error std [m]",
    )
    p.add_argument(
        "--pose-noise-rad",
        type=float,
        default=0.015,
        help="generated building: localizer heading error std [rad]",
    )
    p.add_argument(
        "--office-duration-s",
        type=float,
        help="generated building: cut each run after this many simulated seconds (default: the "
        "whole corridor, ~74 s)",
    )
    p.add_argument(
        "--stop-s",
        type=float,
        default=6.0,
        help="generated building: seconds standing in front of each elevator",
    )
    p.add_argument("--timing-reps", type=int, default=20, help="repetitions of each timing")


def _log(msg: str) -> None:
    print(f"[bench people] {msg}", file=sys.stderr, flush=True)


def _cfg(args) -> PeopleTrackerConfig:
    path = args.config or (REPO / "deploy" / "params" / "people_tracker.yaml")
    cfg = load_config(PeopleTrackerConfig, path if Path(path).exists() else None)
    if getattr(args, "yolo_input_size", None):
        cfg = replace(cfg, yolo_input_size=args.yolo_input_size)
    return replace(cfg, camera_enabled=False) if args.no_camera else cfg


def _first_hits(
    world,
    floor_id: str,
    origin: tuple[float, float],
    angles: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    owner: np.ndarray,
    n_people: int,
    max_m: float,
) -> np.ndarray:
    """Beams (from ``origin`` at ``angles``) whose first hit is each person's circles: counts
    (n_people,)."""
    from services.hw_bridge.raycast import cast_circles, cast_segments

    if n_people == 0:
        return np.zeros(0, np.int64)
    f = world.floors[floor_id]
    r_wall = f.caster.cast(origin[0], origin[1], angles, max_m)
    segs = world.door_segments(floor_id)
    if len(segs):
        r_wall = np.minimum(r_wall, cast_segments(segs, origin[0], origin[1], angles, max_m))
    r_c, idx = cast_circles(centers, radii, origin[0], origin[1], angles, max_m)
    hit = (idx >= 0) & (r_c < r_wall)
    return np.bincount(owner[idx[hit]], minlength=n_people)


def _in_view_lidar(
    world, floor_id: str, origin: tuple[float, float, float], scan, people: list
) -> np.ndarray:
    """A person is in the lidar's view when at least 3 beams reach one of their legs first."""
    from services.hw_bridge.core_people import legs

    if not people:
        return np.zeros(0, bool)
    c = np.vstack([legs(p) for p in people])
    owner = np.repeat(np.arange(len(people)), 2)
    rad = np.full(len(c), world.cfg.people.leg_radius_m)
    angles = scan.angles() + origin[2]
    return _first_hits(world, floor_id, origin[:2], angles, c, rad, owner, len(people), 12.0) >= 3


def _in_lidar_fov(
    world, floor_id: str, origin: tuple[float, float, float], scan, xy: np.ndarray
) -> np.ndarray:
    """Points inside the scan's angular field of view with a clear line of sight (walls, doors)."""
    from services.hw_bridge.raycast import cast_segments

    if len(xy) == 0:
        return np.zeros(0, bool)
    d = np.hypot(xy[:, 0] - origin[0], xy[:, 1] - origin[1])
    ang = np.arctan2(xy[:, 1] - origin[1], xy[:, 0] - origin[0])
    rel = (ang - origin[2] + np.pi) % (2 * np.pi) - np.pi
    lo, hi = scan.angle_min, scan.angle_min + scan.angle_increment * (len(scan.ranges) - 1)
    r = world.floors[floor_id].caster.cast(origin[0], origin[1], ang, 40.0)
    segs = world.door_segments(floor_id)
    if len(segs):
        r = np.minimum(r, cast_segments(segs, origin[0], origin[1], ang, 40.0))
    return (rel >= lo) & (rel <= hi) & (r >= d - 0.3)


def _in_view_camera(
    world, floor_id: str, origin: tuple[float, float, float], half_fov: float, people: list
) -> np.ndarray:
    """A person is in the camera's view when 3+ of 200 column rays reach their body (0.25 m)
    first."""
    if not people:
        return np.zeros(0, bool)
    c = np.array([[p.x, p.y] for p in people])
    angles = origin[2] + np.linspace(-half_fov, half_fov, 200)
    n = _first_hits(
        world,
        floor_id,
        origin[:2],
        angles,
        c,
        np.full(len(c), 0.25),
        np.arange(len(c)),
        len(c),
        12.0,
    )
    return n >= 3


def _place_people(
    world, floor_id: str, center: tuple[float, float], radius_m: float, rng: np.random.Generator
) -> None:
    pl = world.crowd.planners[floor_id]
    xy = np.array([pl.xy_of(i) for i in range(pl.nodes.size)])
    d = np.hypot(xy[:, 0] - center[0], xy[:, 1] - center[1])
    near = np.flatnonzero((d <= radius_m) & (d >= 1.0))
    if near.size == 0:
        return
    people = [p for p in world.crowd.people if p.floor_id == floor_id]
    picks = rng.choice(near, size=min(len(people), near.size), replace=False)
    for p, k in zip(people, picks, strict=False):
        p.x, p.y = float(xy[k, 0]), float(xy[k, 1])


def _world(args, run: int):
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_config import SimConfig
    from shared.building import load_building

    b = load_building(args.building)
    base = SimConfig()
    cfg = replace(
        base,
        seed=args.seed + run,
        people=replace(base.people, elevator_fraction=0.0, pause_s=(1.0, 6.0)),
        camera=replace(base.camera, enabled=not args.no_camera),
    )
    rng = np.random.default_rng(args.seed + run)
    world = World(b, cfg, rng)
    locs = b.floor(args.floor).locations
    spots = [s for s in SPOTS if s in locs] or list(locs)
    x, y, yaw = locs[spots[run % len(spots)]]
    world.add_robot(ROBOT, pose=(args.floor, x, y, yaw))
    world.spawn_people({args.floor: args.people})
    _place_people(world, args.floor, (x, y), args.spawn_radius_m, rng)
    return world, b


class _Scores:
    """CLEAR MOT of the tracks within 5 m of the robot, recall of the leg and camera detections."""

    def __init__(self) -> None:
        self.mot = ClearMot(0.5)
        self.cam_rec, self.leg_rec = Recall(0.5), Recall(0.5)

    def frame(self, world, st, walkers, truth, scan, tracks, leg_dets, cam_batch) -> None:
        """One scan's tracks and detections against the people in view of the sensors."""
        fid = st.floor_id
        lc = world.cfg.lidar
        txy = np.array([[x, y] for _, x, y in truth]).reshape(-1, 2)
        c, s = math.cos(st.yaw), math.sin(st.yaw)
        lx, ly = (
            st.x + c * lc.mount[0] - s * lc.mount[1],
            st.y + s * lc.mount[0] + c * lc.mount[1],
        )
        laser = (lx, ly, st.yaw + lc.mount[2])
        vis = _in_view_lidar(world, fid, laser, scan, walkers)
        d_robot = np.hypot(txy[:, 0] - st.x, txy[:, 1] - st.y) if len(txy) else np.zeros(0)
        need = {
            pid: (x, y)
            for (pid, x, y), v, d in zip(truth, vis, d_robot, strict=True)
            if v and d <= 5.0
        }
        care = [(x, y) for (pid, x, y) in truth if pid not in need]
        near = [t for t in tracks if math.hypot(t.x - st.x, t.y - st.y) <= 5.5]
        seen = _in_lidar_fov(
            world, fid, laser, scan, np.array([[t.x, t.y] for t in near]).reshape(-1, 2)
        )
        hyps = {t.id: (t.x, t.y) for t, v in zip(near, seen, strict=True) if v}
        self.mot.frame(need, hyps, care)
        d_laser = np.hypot(txy[:, 0] - lx, txy[:, 1] - ly) if len(txy) else np.zeros(0)
        leg_truth = [
            (x, y, d) for (_, x, y), v, d in zip(truth, vis, d_laser, strict=True) if v and d <= 8.0
        ]
        self.leg_rec.frame(leg_truth, [(dd.x, dd.y) for dd in leg_dets])
        if cam_batch is not None:
            dets, half_fov, frame = cam_batch
            ct = _camera_truth(world, st, frame, half_fov, walkers, truth)
            self.cam_rec.frame(ct, [(dd.x, dd.y) for dd in dets])

    def summary(self) -> dict:
        m = self.mot.summary()
        return {
            "mota": m["mota"],
            "motp_m": m["motp_m"],
            "id_switches": m["id_switches"],
            "recall_5m": m["recall"],
            "precision": m["precision"],
            "camera_recall_6m": self.cam_rec.recall(6.0),
            "legs_recall_8m": self.leg_rec.recall(8.0),
            "gt_5m": m["gt"],
            "misses_5m": m["misses"],
            "false_positives_5m": m["false_positives"],
            "camera_recall_by_distance": self.cam_rec.by_distance(),
            "legs_recall_by_distance": self.leg_rec.by_distance(),
        }


def _camera_truth(world, st, frame, half_fov: float, walkers, truth) -> list:
    """(x, y, distance) of the people the camera sees within 8 m, inside its field of view."""
    c, s = math.cos(st.yaw), math.sin(st.yaw)
    cm = frame.mount
    cx_, cy_ = st.x + c * cm.x - s * cm.y, st.y + s * cm.x + c * cm.y
    cyaw = st.yaw + cm.yaw
    cvis = _in_view_camera(world, st.floor_id, (cx_, cy_, cyaw), half_fov, walkers)
    ct = []
    for (_, x, y), v in zip(truth, cvis, strict=True):
        dx, dy = x - cx_, y - cy_
        z = dx * math.cos(cyaw) + dy * math.sin(cyaw)  # optical depth
        b = math.atan2(dy, dx) - cyaw
        b = (b + math.pi) % (2 * math.pi) - math.pi
        if v and 0.3 < z and math.hypot(dx, dy) <= 8.0 and abs(b) <= half_fov - 0.03:
            ct.append((x, y, math.hypot(dx, dy)))
    return ct


def _camera_frame(world, pipe: PeoplePipeline, detector, cfg: PeopleTrackerConfig):
    """Detects people in the robot's camera frame and feeds them to the pipeline; returns
    (the pipeline's pending camera detections, half field of view, the frame), or None."""
    from services.people_tracker.core_yolo import frame_points

    frame = world.rgbd(ROBOT)
    if frame is None:
        return None
    pts, half_fov = frame_points(
        detector, frame, cfg.camera_core_fraction, cfg.camera_body_offset_m
    )
    pipe.on_camera(frame.header.stamp_ns, pts, SE2(*frame.mount.as_tuple()), half_fov)
    return (pipe.pending_camera[0] if pipe.pending_camera else [], half_fov, frame)


def _simulate_run(args, cfg: PeopleTrackerConfig, detector, run: int, scores: _Scores) -> float:
    """One run: the robot turning in place among the floor's people, scored scan by scan;
    returns the wall time it took [s]."""
    world, building = _world(args, run)
    pipe = PeoplePipeline(cfg, building)
    lc, cc = world.cfg.lidar, world.cfg.camera
    scan_dt, cam_dt = 1.0 / lc.rate_hz, 1.0 / min(cc.rate_hz, args.camera_hz)
    world.set_cmd_vel(ROBOT, 0.0, args.turn_rps)
    t_end = world.t_s + args.duration_s
    next_cam_t = world.t_s
    wall0 = time.perf_counter()
    while world.t_s < t_end:
        world.step(scan_dt / 2)
        world.step(scan_dt / 2)
        st = world.robot_state(ROBOT)
        fid = st.floor_id
        pose = PoseEstimate(
            header=Header(world.stamp_ns, f"{fid}/map", ROBOT),
            floor_id=fid,
            pose=Pose2D(st.x, st.y, st.yaw),
            converged=True,
        )
        pipe.on_pose(pose)
        walkers = world.crowd.on_floor(fid)
        truth = [(p.id, p.x, p.y) for p in walkers]
        cam_batch = None
        if detector is not None and world.t_s >= next_cam_t - 1e-9:
            next_cam_t += cam_dt
            cam_batch = _camera_frame(world, pipe, detector, cfg)
        scan = world.scan(ROBOT)
        tracks = pipe.on_scan(scan)
        if tracks is not None:
            scores.frame(world, st, walkers, truth, scan, tracks, pipe.last_leg_dets, cam_batch)
    return time.perf_counter() - wall0


def simulate(args, cfg: PeopleTrackerConfig, detector) -> dict:
    scores = _Scores()
    for run in range(args.runs):
        wall_s = _simulate_run(args, cfg, detector, run, scores)
        _log(
            f"run {run + 1}/{args.runs}: {args.duration_s:.0f} s simulated in {wall_s:.1f} s; "
            f"so far mota {scores.mot.summary()['mota']:.3f}, gt {scores.mot.gt}"
        )
    return scores.summary()


def tracker_ms(reps: int) -> float:
    """Median ms of one update with 20 confirmed tracks and 20 detections."""
    rng = np.random.default_rng(0)
    tr = PeopleTracker(TrackerParams())
    xy = np.stack(np.meshgrid(np.arange(5) * 1.5, np.arange(4) * 1.5), -1).reshape(-1, 2)
    cov = np.eye(2) * 0.08**2
    times = []
    for k in range(30 + reps * 10):
        t = k * 50_000_000
        dets = [
            Detection(
                float(x + rng.normal(0, 0.03)),
                float(y + rng.normal(0, 0.03)),
                cov,
                ("legs",),
                0.9,
                t,
            )
            for x, y in xy
        ]
        t0 = time.perf_counter()
        tr.update(dets, t)
        if k >= 30:
            times.append((time.perf_counter() - t0) * 1e3)
    assert len(tr.confirmed()) == 20
    return round(float(np.median(times)), 3)


def yolo_ms(detector, image: np.ndarray, size: int, reps: int) -> tuple[float, float]:
    """Median wall ms and median process CPU ms (both threads) of one detection at ``size``."""
    detector.net.width = detector.net.height = detector.input_size = size
    for _ in range(3):
        detector.detect(image)
    wall, cpu = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        detector.detect(image)
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return round(float(np.median(wall)), 2), round(float(np.median(cpu)), 2)


def run(args: argparse.Namespace) -> dict:
    import cv2

    from services.people_tracker.core_yolo import YoloDetector
    from services.people_tracker.weights import WeightsError

    cfg = _cfg(args)
    detector = None
    if cfg.camera_enabled:
        try:
            detector = YoloDetector(
                cfg.model_path(),
                cfg.yolo_input_size,
                cfg.yolo_score_threshold,
                cfg.yolo_nms_iou,
                cfg.torch_threads,
            )
        except WeightsError as exc:
            from shared.cli import CliError

            raise CliError(str(exc)) from None
    if args.building == "generated":
        return _run_generated(args, cfg, detector)
    args.runs = args.runs or 3
    out: dict = {
        "people": args.people,
        "runs": args.runs,
        "duration_s": args.duration_s,
        "yolo_input_size": cfg.yolo_input_size,
    }
    _log("timing the tracker")
    out["tracker_ms"] = tracker_ms(max(args.timing_reps, 5))
    _log(f"simulating {args.runs} runs of {args.duration_s:.0f} s with {args.people} people")
    out.update(simulate(args, cfg, detector))
    if detector is not None:
        world, _ = _world(args, 0)
        frame = world.rgbd(ROBOT)
        img = cv2.cvtColor(
            cv2.imdecode(np.frombuffer(frame.rgb_jpeg, np.uint8), cv2.IMREAD_COLOR),
            cv2.COLOR_BGR2RGB,
        )
        _log("timing YOLOv3-tiny at 320 and 416 (2 threads)")
        import os

        load0 = os.getloadavg()[0]
        out["yolo_ms_320"], out["yolo_cpu_ms_320"] = yolo_ms(detector, img, 320, args.timing_reps)
        out["yolo_ms_416"], out["yolo_cpu_ms_416"] = yolo_ms(detector, img, 416, args.timing_reps)
        import torch

        torch.set_num_threads(1)  # for comparison: one thread never waits for a descheduled partner
        out["yolo_ms_416_1thread"], _ = yolo_ms(detector, img, 416, args.timing_reps)
        torch.set_num_threads(cfg.torch_threads)
        out["load_avg_1m"] = round(
            (load0 + os.getloadavg()[0]) / 2, 2
        )  # the machine is shared: context for the timings
    out["targets"] = {
        "mota>=0.8": out["mota"] >= 0.8,
        "recall_5m>=0.9": out["recall_5m"] >= 0.9,
        "tracker_ms<=3": out["tracker_ms"] <= 3.0,
        "yolo_ms_416<=120": out.get("yolo_ms_416", float("inf")) <= 120.0,
    }
    return out


def _run_generated(args: argparse.Namespace, cfg: PeopleTrackerConfig, detector) -> dict:
    """The corridor runs on a generated office building (``bench_office``); YOLO is timed by the
    GDC bench."""
    from services.people_tracker.bench.office import run_office

    args.runs = args.runs or 1
    out: dict = {
        "runs": args.runs,
        "camera": detector is not None,
        "yolo_input_size": cfg.yolo_input_size,
    }
    _log("timing the tracker")
    out["tracker_ms"] = tracker_ms(max(args.timing_reps, 5))
    out.update(run_office(args, cfg, detector, _log))
    targets: dict[str, bool] = {"tracker_ms<=3": out["tracker_ms"] <= 3.0}
    for n in args.office_people:
        r = out[f"people_{n}"]
        targets[f"people_{n}.precision>=0.9"] = r["precision"] >= 0.9
        targets[f"people_{n}.false_tracks_per_min<=1"] = r["false_tracks_per_min"] <= 1.0
        if n >= 10:
            targets[f"people_{n}.mota>=0.8"] = r["mota"] >= 0.8
            targets[f"people_{n}.recall_5m>=0.9"] = r["recall_5m"] >= 0.9
    out["targets"] = targets
    return out
