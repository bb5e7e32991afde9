"""people_tracker node: wires the bus to ``PeoplePipeline`` (keys and types in README.md).

Scans drive the output: each LaserScan runs the leg detector and the tracker and publishes
PeopleTracks at scan rate. Camera frames never queue: the subscriber keeps only the latest
frame and a worker thread runs YOLOv3-tiny on whatever is latest when it becomes free; frames
replaced before the worker took them are counted as skipped.
"""

from __future__ import annotations

import logging
import threading
import time

from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.core_lantern import floor_doors, read_frame
from services.people_tracker.core_pipeline import PeoplePipeline
from services.people_tracker.core_yolo import YoloDetector, frame_points
from services.people_tracker.spec import SPEC
from services.people_tracker.weights import WeightsError
from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.clock import Clock, WallClock
from shared.config import ConfigError
from shared.geometry import SE2
from shared.msgs import (
    DoorState,
    HallLantern,
    Header,
    LaserScan,
    OccupancyGrid,
    PeopleTracks,
    PoseEstimate,
    RGBDFrame,
)
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.people_tracker")


def build(ctx: ServiceContext) -> PeopleTrackerNode:
    try:
        return PeopleTrackerNode(
            ctx.bus, ctx.robot, ctx.config, ctx.building, ctx.clock, scan_thread=True
        )
    except WeightsError as exc:
        raise ConfigError(str(exc)) from None


class PeopleTrackerNode:
    def __init__(
        self,
        bus: Bus,
        robot: str,
        config: PeopleTrackerConfig,
        building: Building | None = None,
        clock: Clock | None = None,
        detector: YoloDetector | None = None,
        camera_thread: bool = True,
        scan_thread: bool = False,
    ) -> None:
        self.robot = robot
        self.cfg = config
        self.node = Node.for_spec(
            SPEC, bus, robot, clock or WallClock(), building.name if building else ""
        )
        self.pipe = PeoplePipeline(config, building)
        self.building = building
        self._lantern_ns: int | None = None  # stamp of the last frame read for hall lanterns
        self._lock = threading.Lock()
        self._frame: RGBDFrame | None = None
        self._frame_ready = threading.Event()
        self._stop = threading.Event()
        self._worker: threading.Thread | None = None
        self.detector = detector
        if config.camera_enabled and detector is None:
            try:
                self.detector = YoloDetector(
                    config.model_path(),
                    config.yolo_input_size,
                    config.yolo_score_threshold,
                    config.yolo_nms_iou,
                    config.torch_threads,
                )
            except WeightsError as exc:
                raise WeightsError(f"people_tracker: {exc}") from None
        self._camera_thread = camera_thread and self.detector is not None
        self._scan_thread = (
            scan_thread  # scans processed by a worker, the newest first (else in the callback)
        )
        self._scan: LaserScan | None = None
        self._scan_ready = threading.Event()
        self._scan_worker: threading.Thread | None = None
        self.frames_done = 0
        self.camera_ms = 0.0  # moving average of one detection (decode, YOLO, depth)
        self.scan_ms = 0.0  # moving average of one scan (legs, fusion, tracking, car)

    # -- wiring ------------------------------------------------------------------------------------
    def activate(self) -> None:
        n, r = self.node, self.robot
        n.subscribe(keys.nav_pose(r), PoseEstimate, self._on_pose)
        n.subscribe(keys.scan(r), LaserScan, self._on_scan)
        n.subscribe(keys.elevator_door(r), DoorState, self._on_door)
        n.subscribe(keys.robot_map(r), OccupancyGrid, self._on_map)
        if self.detector is not None or self.cfg.lantern.enabled:
            n.subscribe(keys.rgbd(r), RGBDFrame, self._on_rgbd)
        if self._camera_thread:
            self._worker = threading.Thread(
                target=self._camera_loop, name="people-camera", daemon=True
            )
            self._worker.start()
        if self._scan_thread:
            self._scan_worker = threading.Thread(
                target=self._scan_loop, name="people-scans", daemon=True
            )
            self._scan_worker.start()
        n.activate()
        grid = n.query_one(
            keys.robot_map(r), OccupancyGrid, timeout_s=1.0
        )  # latched map for a late joiner
        if grid is not None:
            self._on_map(keys.robot_map(r), grid)

    def tick(self) -> None:
        self.node.tick()

    def on_reconnect(self) -> None:
        """After a router outage: the latched map again (a push during the outage was lost)."""
        grid = self.node.query_one(keys.robot_map(self.robot), OccupancyGrid, timeout_s=1.0)
        if grid is not None:
            self._on_map(keys.robot_map(self.robot), grid)

    def close(self) -> None:
        self._stop.set()
        self._frame_ready.set()
        self._scan_ready.set()
        for worker in (self._worker, self._scan_worker):
            if worker is not None:
                worker.join(5.0)
        self.node.close()

    # -- callbacks ---------------------------------------------------------------------------------
    def _on_pose(self, key: str, msg: PoseEstimate) -> None:
        with self._lock:
            self.pipe.on_pose(msg)

    def _on_map(self, key: str, msg: OccupancyGrid) -> None:
        with self._lock:
            self.pipe.on_map(msg)

    def _on_door(self, key: str, msg: DoorState) -> None:
        with self._lock:
            self.pipe.on_door(msg)

    def _on_rgbd(self, key: str, msg: RGBDFrame) -> None:
        if self.cfg.lantern.enabled:
            self.read_lanterns(msg)
        if self.detector is None:
            return
        with self._lock:
            if self._frame is not None:
                self.node.stats.dropped[key] += (
                    1  # replaced before the detector took it (or rate-limited)
                )
            self._frame = msg
        self._frame_ready.set()

    def _on_scan(self, key: str, msg: LaserScan) -> None:
        if not self._scan_thread:
            self._process_scan(msg)
            return
        with self._lock:
            if self._scan is not None:
                self.node.stats.dropped[key] += 1  # a newer scan came before the last was processed
            self._scan = msg
        self._scan_ready.set()

    def _scan_loop(self) -> None:
        """Always the newest scan: a tracker that falls behind skips scans instead of publishing
        ever older people (nav slows, then stops, on old tracks)."""
        while not self._stop.is_set():
            self._scan_ready.wait(0.5)
            with self._lock:
                msg, self._scan = self._scan, None
                self._scan_ready.clear()
            if msg is None:
                continue
            t0 = time.monotonic()
            try:
                self._process_scan(msg)
            except Exception as exc:  # noqa: BLE001 - counted like a callback's; the worker goes on
                self.node.callback_error(keys.scan(self.robot), exc)
            if self.cfg.scan_max_rate_hz > 0:  # scans in the meantime are replaced (counted)
                self._stop.wait(max(0.0, t0 + 1.0 / self.cfg.scan_max_rate_hz - time.monotonic()))

    def _process_scan(self, msg: LaserScan) -> None:
        t0 = time.perf_counter()
        with self._lock:
            tracks = self.pipe.on_scan(msg)
            if tracks is None:
                self.node.stats.set_status(
                    "degraded", "no robot pose (liftnav/<robot>/nav/pose) for the scan's stamp"
                )
                return
            car = self.pipe.car(tracks)
            floor = self.pipe.floor_id
            self.scan_ms = (
                0.9 * self.scan_ms + 0.1 * (time.perf_counter() - t0) * 1e3
                if self.scan_ms
                else (time.perf_counter() - t0) * 1e3
            )
            if self.pipe.map_source or not self.cfg.wall_filter:
                cam = (
                    f"camera {self.camera_ms:.0f} ms/frame at {self.cfg.yolo_input_size}, "
                    if self.detector is not None
                    else ""
                )
                self.node.stats.set_status(
                    "ok", f"{cam}{self.scan_ms:.1f} ms/scan, {len(tracks)} tracks"
                )
            else:
                self.node.stats.set_status("degraded", "no static map yet: wall filter off")
        out = PeopleTracks(
            header=Header(msg.header.stamp_ns, f"{floor}/map", self.robot),
            floor_id=floor,
            tracks=tracks,
            car=car,
        )
        self.node.publish(keys.people(self.robot), out)
        self.node.tick()

    def read_lanterns(self, msg: RGBDFrame) -> None:
        """Publish the hall lanterns in view of this frame (those out of view: nothing)."""
        stamp, rate_hz = msg.header.stamp_ns, self.cfg.lantern.max_rate_hz
        if (
            rate_hz
            and self._lantern_ns is not None
            and 0 <= stamp - self._lantern_ns < 1e9 / rate_hz
        ):
            return
        with self._lock:
            pose = self.pipe.poses.at(stamp, self.cfg.pose_max_age_s)
            floor = self.pipe.floor_id
        if pose is None or not floor:
            return
        self._lantern_ns = stamp
        try:
            readings = read_frame(msg, pose, floor_doors(self.building, floor), self.cfg.lantern)
        except ValueError as exc:
            if self.detector is None:  # else the detector's worker counts the bad frame
                self.node.stats.decode_error(keys.rgbd(self.robot), exc)
            return
        for r in readings:
            out = HallLantern(
                header=Header(stamp, f"{floor}/map", self.robot),
                elevator_id=r.elevator_id,
                floor_id=floor,
                direction=r.direction,
                confidence=round(r.confidence, 3),
            )
            self.node.publish(keys.elevator_lantern(self.robot), out)

    # -- camera ------------------------------------------------------------------------------------
    def process_latest_frame(self) -> bool:
        """Run the detector on the latest frame, if any (the worker's step; tests call it
        directly)."""
        with self._lock:
            frame, self._frame = self._frame, None
            self._frame_ready.clear()
        if frame is None or self.detector is None:
            return False
        t0 = time.perf_counter()
        try:
            points, half_fov = frame_points(
                self.detector, frame, self.cfg.camera_core_fraction, self.cfg.camera_body_offset_m
            )
        except ValueError as exc:
            self.node.stats.decode_error(keys.rgbd(self.robot), exc)
            return False
        with self._lock:
            self.pipe.on_camera(
                frame.header.stamp_ns, points, SE2(*frame.mount.as_tuple()), half_fov
            )
        ms = (time.perf_counter() - t0) * 1e3
        self.camera_ms = 0.8 * self.camera_ms + 0.2 * ms if self.camera_ms else ms
        self.frames_done += 1
        return True

    def _camera_loop(self) -> None:
        while not self._stop.is_set():
            self._frame_ready.wait(0.5)
            if self._stop.is_set():
                break
            t0 = time.monotonic()
            try:
                self.process_latest_frame()
            except (
                Exception
            ):  # the worker must survive a bad frame; the error is logged with its trace
                log.exception("camera frame failed")
            if self.cfg.camera_max_rate_hz:  # frames arriving meanwhile replace each other
                rtf = getattr(
                    self.node.clock, "real_time_factor", lambda: 1.0
                )()  # the rate in the clock's time
                period_s = 1.0 / (self.cfg.camera_max_rate_hz * min(max(rtf, 0.01), 100.0))
                self._stop.wait(max(0.0, period_s - (time.monotonic() - t0)))
