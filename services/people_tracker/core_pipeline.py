"""The people pipeline without any transport: detections from both sensors into the floor's map
frame, fusion, tracking, static-map filtering and the car summary (Linder et al. 2016's
detection -> fusion -> tracking -> filtering chain).

Messages go in (PoseEstimate, LaserScan, camera person points, OccupancyGrid, DoorState) with
their stamps; ``on_scan`` returns the tracks to publish. The camera's neural network runs
elsewhere (the node's worker thread, or the bench): this core only receives its person points
in the base frame, with the stamp of their frame.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.core_car_occupancy import car_in_view, car_occupancy
from services.people_tracker.core_legs import detect_people
from services.people_tracker.core_scan_align import align_scan
from services.people_tracker.core_static import (
    car_geometry,
    carve_cars,
    door_zone_test,
    grid_wall_test,
)
from services.people_tracker.core_tracker import (
    Detection,
    PeopleTracker,
    camera_noise,
    fuse_detections,
    legs_noise,
)
from services.people_tracker.core_yolo import PersonPoint
from shared.building import Building
from shared.distance_field import DistanceField
from shared.doors import fresh_doors
from shared.geometry import SE2
from shared.msgs import CarOccupancy, DoorState, LaserScan, OccupancyGrid, PoseEstimate, Track


@dataclass(frozen=True)
class CameraView:
    """Where the camera looked for a batch of points: for the tracker's coverage test."""

    stamp_ns: int
    pose: SE2  # camera pose in the map frame
    half_fov_rad: float
    max_range_m: float


class PoseBuffer:
    """Recent robot poses (map frame) by stamp; linear interpolation between neighbours."""

    def __init__(self, max_len: int = 200) -> None:
        self.stamps: list[int] = []
        self.poses: list[SE2] = []
        self.max_len = max_len

    def add(self, stamp_ns: int, pose: SE2) -> None:
        if self.stamps and stamp_ns < self.stamps[-1]:
            self.clear()  # time went backwards (sim restart, replay): start over
        self.stamps.append(stamp_ns)
        self.poses.append(pose)
        if len(self.stamps) > self.max_len:
            del self.stamps[0], self.poses[0]

    def clear(self) -> None:
        self.stamps.clear()
        self.poses.clear()

    def at(self, stamp_ns: int, max_age_s: float) -> SE2 | None:
        if not self.stamps:
            return None
        i = bisect.bisect_left(self.stamps, stamp_ns)
        if 0 < i < len(self.stamps):
            t0, t1 = self.stamps[i - 1], self.stamps[i]
            a, b = self.poses[i - 1], self.poses[i]
            f = (stamp_ns - t0) / max(t1 - t0, 1)
            dyaw = math.remainder(b.yaw - a.yaw, 2 * math.pi)
            return SE2(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), a.yaw + f * dyaw)
        j = 0 if i == 0 else len(self.stamps) - 1
        if abs(self.stamps[j] - stamp_ns) * 1e-9 > max_age_s:
            return None
        return self.poses[j]


class PeoplePipeline:
    def __init__(self, cfg: PeopleTrackerConfig, building: Building | None = None) -> None:
        self.cfg = cfg
        self.building = building
        self.tracker = PeopleTracker(cfg.tracker)
        self.legs = cfg.legs
        self.car_params = cfg.car
        self.poses = PoseBuffer()
        self.floor_id = ""
        self.map_source = ""  # "robot_map" | "building" | ""
        self.doors: dict[
            str, DoorState
        ] = {}  # latest DoorState per elevator (the monitor reports each in range)
        self._grid: OccupancyGrid | None = None
        self.pending_camera: tuple[list[Detection], CameraView] | None = None
        self.last_camera_view: CameraView | None = None
        self.last_scan_points: np.ndarray = np.zeros((0, 2))
        self.no_pose_drops = 0
        self.last_leg_dets: list[Detection] = []
        self.field: DistanceField | None = (
            None  # distance to the static map's walls (alignment, structure test)
        )
        self._door_lines: Callable[[np.ndarray], np.ndarray] | None = None
        self.map_correction = SE2(
            0.0, 0.0, 0.0
        )  # scan-to-map correction of the localizer's pose (map -> map)
        self.align_inliers = 0
        self.structure_rejects = 0  # leg-shaped scan segments dropped for lying on mapped structure

    # -- inputs ------------------------------------------------------------------------------------
    def on_pose(self, msg: PoseEstimate) -> None:
        if msg.floor_id and msg.floor_id != self.floor_id:
            self.floor_id = msg.floor_id
            self.tracker.reset()
            self.poses.clear()
            self.pending_camera = None
            self.map_source = ""
            self.tracker.set_static_map(None)
            self.tracker.set_near_structure(None)
            self.field = None
            grid = self._grid
            if grid is not None and grid.floor_id in ("", self.floor_id):
                self.on_map(grid)
            else:
                self._building_map()
            self._door_zones()
        self.poses.add(msg.header.stamp_ns, SE2(*msg.pose.as_tuple()))

    def on_map(self, msg: OccupancyGrid) -> None:
        """The robot's current map (map_mux): its occupied cells are walls for the detection
        filter."""
        if not self.cfg.wall_filter or msg.data.size == 0:
            return
        self._grid = msg
        if msg.floor_id and self.floor_id and msg.floor_id != self.floor_id:
            return
        self._set_map(msg.data, msg.resolution_m, (msg.origin.x, msg.origin.y))
        self.map_source = "robot_map"

    def _building_map(self) -> None:
        if (
            not self.cfg.wall_filter
            or self.building is None
            or self.floor_id not in self.building.floors
        ):
            return
        m = self.building.load_map(self.floor_id)
        self._set_map(m.grid, m.resolution_m, (m.origin[0], m.origin[1]))
        self.map_source = "building"

    def _set_map(
        self, grid: np.ndarray, resolution_m: float, origin_xy: tuple[float, float]
    ) -> None:
        """The wall filter, the alignment's distance field and the leg detector's structure test
        from a floor map."""
        c = self.cfg
        g = np.asarray(grid)
        doors: list = []
        if self.building is not None and self.floor_id in self.building.floors:
            if c.carve_cars:
                g = carve_cars(
                    g, resolution_m, origin_xy, car_geometry(self.building, self.floor_id)
                )
            doors = [
                (e.stops[self.floor_id].left, e.stops[self.floor_id].right)
                for e in self.building.elevators.values()
                if self.floor_id in e.stops
            ]
        test = grid_wall_test(
            g,
            resolution_m,
            origin_xy,
            c.wall_occupied_threshold,
            c.wall_margin_m,
            c.wall_unknown_is_wall,
            c.small_blob_cells,
            c.small_blob_margin_m,
        )
        self.field = DistanceField.from_mask(
            (g >= c.wall_occupied_threshold) | (g < 0),
            resolution_m,
            origin_xy,
            cap_m=1.0,
            outside="cap",
        )
        self._door_lines = door_zone_test(doors, c.structure_point_m) if doors else None
        self.map_correction = SE2(0.0, 0.0, 0.0)
        self.tracker.set_static_map(lambda xy: test(self.map_correction.apply(xy)))
        if c.structure_near_m > 0:
            self.tracker.set_near_structure(
                lambda xy: self.field.at(self.map_correction.apply(xy)) < c.structure_near_m
            )

    def _on_structure(self, base_pts: np.ndarray, pose: SE2) -> np.ndarray:
        """Which returns (base frame) lie on mapped structure: walls, furniture, car walls, door
        lines."""
        xy = self.map_correction.apply(pose.apply(base_pts))
        on = self.field.at(xy) < self.cfg.structure_point_m
        if self._door_lines is not None:
            on |= self._door_lines(xy)
        return on

    def _door_zones(self) -> None:
        b = self.building
        if b is None or self.cfg.door_no_birth_m <= 0:
            self.tracker.set_no_birth(None)
            return
        doors = [
            (e.stops[self.floor_id].left, e.stops[self.floor_id].right)
            for e in b.elevators.values()
            if self.floor_id in e.stops
        ]
        self.tracker.set_no_birth(
            door_zone_test(doors, self.cfg.door_no_birth_m) if doors else None
        )

    def on_door(self, msg: DoorState) -> None:
        if msg.elevator_id:
            self.doors[msg.elevator_id] = msg

    def open_door(self) -> DoorState | None:
        """The open door of this floor nearest the robot, among those reported with the latest
        scan."""
        if not self.doors or self.building is None:
            return None
        pose = self.poses.poses[-1] if self.poses.poses else None
        best, best_d = None, math.inf
        for d in fresh_doors(self.doors).values():
            e = self.building.elevators.get(d.elevator_id)
            other_floor = d.floor_id and d.floor_id != self.floor_id
            if d.state != "open" or e is None or self.floor_id not in e.stops or other_floor:
                continue
            dist = (
                math.dist(e.stops[self.floor_id].center, (pose.x, pose.y))
                if pose is not None
                else 0.0
            )
            if dist < best_d:
                best, best_d = d, dist
        return best

    def on_camera(
        self, stamp_ns: int, points: list[PersonPoint], mount: SE2, half_fov_rad: float
    ) -> bool:
        """Queue the camera's person points (base frame) of a frame; False if no pose for its
        stamp."""
        pose = self.poses.at(stamp_ns, self.cfg.pose_max_age_s)
        if pose is None:
            self.no_pose_drops += 1
            return False
        cam = pose @ mount
        dets = []
        for p in points:
            if p.depth_m > self.cfg.camera_max_range_m:
                continue
            mx, my = pose.apply(np.array([p.x, p.y]))
            rng_m = math.hypot(mx - cam.x, my - cam.y)
            bearing = math.atan2(my - cam.y, mx - cam.x)
            cov = camera_noise(
                rng_m, bearing, self.cfg.camera_base_std_m, self.cfg.camera_quad_coeff
            )
            dets.append(Detection(float(mx), float(my), cov, ("camera",), p.score, stamp_ns))
        view = CameraView(stamp_ns, cam, half_fov_rad, self.cfg.camera_max_range_m)
        self.pending_camera = (dets, view)
        return True

    def on_scan(self, scan: LaserScan) -> list[Track] | None:
        """Detect legs, fuse with pending camera points, update the tracker; None without a pose."""
        stamp = scan.header.stamp_ns
        pose = self.poses.at(stamp, self.cfg.pose_max_age_s)
        if pose is None:
            self.no_pose_drops += 1
            return None
        leg_dets: list[Detection] = []
        mount = scan.mount.as_tuple()
        self._keep_scan_points(scan, pose)
        self._align(pose @ SE2(*mount))
        if self.cfg.legs_enabled and len(scan.ranges):
            on_structure = None
            if self.field is not None and self.cfg.structure_point_m > 0:

                def on_structure(pts: np.ndarray, pose: SE2 = pose) -> np.ndarray:
                    return self._on_structure(pts, pose)

            rejected: list = []
            people = detect_people(
                scan.ranges, scan.angles(), mount, self.legs, scan.range_min, on_structure, rejected
            )
            self.structure_rejects += len(rejected)
            for p in people:
                mx, my = pose.apply(np.array([p.x, p.y]))
                cov = legs_noise(
                    0.0, 0.0, p.n_legs, self.cfg.legs_pair_std_m, self.cfg.legs_lone_std_m
                )
                leg_dets.append(
                    Detection(float(mx), float(my), cov, ("legs",), p.confidence, stamp)
                )
        self.last_leg_dets = leg_dets
        batches: list[tuple[list[Detection], int]] = []
        if self.pending_camera is not None:
            cam_dets, view = self.pending_camera
            self.pending_camera = None
            self.last_camera_view = view
            if abs(view.stamp_ns - stamp) * 1e-9 <= self.cfg.fuse_window_s:
                leg_dets = fuse_detections(cam_dets, leg_dets, self.cfg.tracker.fuse_gate_chi2)
            else:
                batches.append((cam_dets, view.stamp_ns))
        batches.append((leg_dets, stamp))
        lidar_range = min(
            self.cfg.legs.max_range_m, float(scan.range_max) if scan.range_max > 0 else 1e9
        )
        for dets, t in sorted(batches, key=lambda b: b[1]):
            self.tracker.update(dets, t, self._coverage(pose, lidar_range))
        return [
            to_track(t)
            for t in self.tracker.confirmed()
            if t.confidence >= self.cfg.publish_min_confidence
        ]

    # -- outputs -----------------------------------------------------------------------------------
    def car(self, tracks: list[Track]) -> CarOccupancy | None:
        """The car summary when the robot looks into an open car of this floor; else None."""
        d = self.open_door()
        if d is None:
            return None
        e = self.building.elevators[d.elevator_id]
        door = e.stops[self.floor_id]
        pose = self.poses.poses[-1] if self.poses.poses else None
        if pose is None or not car_in_view(pose.as_tuple(), door.center, self.car_params):
            return CarOccupancy(elevator_id=e.id, observed=False)
        poly = door.car_polygon(e.car_width_m, e.car_depth_m)
        return car_occupancy(
            e.id, tracks, poly, door.left, door.right, self.car_params, self.last_scan_points
        )

    # -- internals ---------------------------------------------------------------------------------
    def _keep_scan_points(self, scan: LaserScan, pose: SE2) -> None:
        r = np.asarray(scan.ranges, np.float64)
        ok = np.isfinite(r) & (r > 0)
        a = scan.angles()[ok]
        pts = np.stack([r[ok] * np.cos(a), r[ok] * np.sin(a)], 1)
        self.last_scan_points = (
            (pose @ SE2(*scan.mount.as_tuple())).apply(pts) if len(pts) else np.zeros((0, 2))
        )

    def _align(self, laser: SE2) -> None:
        """Re-estimate the scan-to-map correction (identity when the scan does not support one)."""
        if self.field is None or not self.cfg.wall_align:
            return
        self.map_correction, self.align_inliers = align_scan(
            self.field, self.last_scan_points, (laser.x, laser.y), self.cfg.align
        )

    def _coverage(self, pose: SE2, lidar_range_m: float) -> Callable[[np.ndarray], np.ndarray]:
        view = self.last_camera_view

        def covered(xy: np.ndarray) -> np.ndarray:
            d = np.hypot(xy[:, 0] - pose.x, xy[:, 1] - pose.y)
            vis = d <= lidar_range_m if self.cfg.legs_enabled else np.zeros(len(xy), bool)
            if view is not None:
                dc = np.hypot(xy[:, 0] - view.pose.x, xy[:, 1] - view.pose.y)
                b = np.arctan2(xy[:, 1] - view.pose.y, xy[:, 0] - view.pose.x) - view.pose.yaw
                b = (b + np.pi) % (2 * np.pi) - np.pi
                vis |= (dc <= view.max_range_m) & (np.abs(b) <= view.half_fov_rad)
            return vis

        return covered


def to_track(t) -> Track:
    return Track(
        id=t.id,
        x=float(t.kf.x[0]),
        y=float(t.kf.x[1]),
        vx=float(t.kf.x[2]),
        vy=float(t.kf.x[3]),
        covariance=[float(v) for v in t.kf.P.ravel()],
        confidence=round(float(t.confidence), 4),
        sensors=sorted(t.sensors_seen),
    )
