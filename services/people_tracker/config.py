"""people_tracker parameters (``deploy/params/people_tracker.yaml``), validated on load."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from services.people_tracker.core_align import AlignParams
from services.people_tracker.core_car import CarParams
from services.people_tracker.core_legs import LegParams
from services.people_tracker.core_tracker import TrackerParams
from shared.config import ConfigError

REPO = Path(__file__).resolve().parents[2]



@dataclass(frozen=True)
class PeopleTrackerConfig:
    # camera detector
    camera_enabled: bool = True
    model_dir: str = "models/yolov3-tiny"  # relative to the repository root unless absolute
    yolo_input_size: int = 416  # 320 or 416 (any multiple of 32)
    yolo_score_threshold: float = 0.3
    yolo_nms_iou: float = 0.45
    torch_threads: int = 2
    camera_max_rate_hz: float = 4.0  # run the detector at most this often (0: every frame); bounds its CPU share
    camera_core_fraction: float = 0.4  # share of the box (w and h) whose depths are used
    camera_body_offset_m: float = 0.12  # body centre behind the visible surface
    camera_max_range_m: float = 8.0
    camera_base_std_m: float = 0.08
    camera_quad_coeff: float = 0.01  # depth std grows by this * range^2 [m/m^2]
    # lidar leg detector
    legs_enabled: bool = True
    legs_jump_m: float = 0.13
    legs_min_points: int = 3
    legs_max_range_m: float = 10.0
    legs_max_pair_m: float = 0.55
    legs_min_score: float = 0.5
    legs_pair_std_m: float = 0.08
    legs_lone_std_m: float = 0.15
    # fusion and tracking
    fuse_window_s: float = 0.12  # camera and legs within this are fused into one detection
    fuse_gate_chi2: float = 9.2
    accel_noise_mps2: float = 1.5
    gate_chi2: float = 11.8
    confirm_hits: int = 3
    confirm_hits_near_structure: int = 6  # ... for a lidar-only track born within structure_near_m of mapped structure
    structure_near_m: float = 0.4
    tentative_timeout_s: float = 0.6
    merge_m: float = 0.4  # two tracks closer than this for merge_s are one person: the younger goes
    merge_s: float = 0.3
    max_coast_s: float = 2.5
    max_position_std_m: float = 1.2
    birth_min_confidence: float = 0.3
    publish_min_confidence: float = 0.35  # confirmed tracks below this are kept but not published
    miss_decay_per_s: float = 0.6  # track confidence *= this per second unseen where a sensor looks
    wall_filter: bool = True
    wall_occupied_threshold: int = 65  # grid cells >= this are walls
    wall_margin_m: float = 0.15  # detections closer than this to a wall cell are dropped
    wall_unknown_is_wall: bool = True  # unknown map cells (-1) filter like walls
    carve_cars: bool = True  # the elevator cars are free space for the wall filter (maps show closed doors)
    structure_point_m: float = 0.07  # a scan return this close to a mapped wall cell / door line is structure (0 = off)
    wall_align: bool = True  # align each scan to the static map before the wall filter (core_align)
    align_prior_xy_m: float = 0.15  # the localizer's typical error: prior of the alignment
    align_prior_yaw_rad: float = 0.04
    small_blob_cells: int = 20  # occupied blobs this small (chair legs, posts) ...
    small_blob_margin_m: float = 0.35  # ... drop detections within this of them
    door_no_birth_m: float = 0.15  # no track starts this close to an elevator door line (0 = off)
    pose_max_age_s: float = 0.5  # a detection is placed only with a pose this close in time
    # car occupancy
    car_person_radius_m: float = 0.3
    car_doorway_depth_m: float = 0.35
    car_exit_speed_mps: float = 0.25
    car_max_view_m: float = 6.0
    car_view_half_angle_rad: float = 1.0

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, fix: str) -> None:
            if not ok:
                raise ConfigError(f"people_tracker config: {name} = {getattr(self, name)!r} is invalid ({fix})")

        def pos(name: str, fix: str = "use a positive number") -> None:
            v = getattr(self, name)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, fix)

        need(self.yolo_input_size >= 64 and self.yolo_input_size % 32 == 0, "yolo_input_size", "a multiple of 32, e.g. 320 or 416")
        need(0 < self.yolo_score_threshold < 1, "yolo_score_threshold", "use 0 .. 1, e.g. 0.3")
        need(0 < self.yolo_nms_iou < 1, "yolo_nms_iou", "use 0 .. 1, e.g. 0.45")
        need(self.camera_max_rate_hz >= 0, "camera_max_rate_hz", "use 0 (every frame) or a rate in Hz, e.g. 4")
        need(1 <= self.torch_threads <= 64, "torch_threads", "use 1 .. 64 (2 on the robot)")
        need(0 < self.camera_core_fraction <= 1, "camera_core_fraction", "use 0 .. 1, e.g. 0.4")
        need(0 <= self.camera_body_offset_m < 0.5, "camera_body_offset_m", "use 0 .. 0.5 m")
        need(self.legs_min_points >= 2, "legs_min_points", "use at least 2")
        need(0 < self.legs_min_score <= 1, "legs_min_score", "use 0 .. 1")
        need(self.confirm_hits >= 1, "confirm_hits", "use at least 1")
        need(self.confirm_hits_near_structure >= 1, "confirm_hits_near_structure", "use at least 1 (= confirm_hits: no extra)")
        need(0 <= self.structure_near_m < 2, "structure_near_m", "use 0 (off) .. 2 m, e.g. 0.4")
        need(0 <= self.wall_occupied_threshold <= 100, "wall_occupied_threshold", "use 0 .. 100")
        need(0 <= self.door_no_birth_m < 1, "door_no_birth_m", "use 0 .. 1 m (0 = off)")
        need(self.small_blob_cells >= 0, "small_blob_cells", "use 0 (off) or a cell count, e.g. 20")
        need(0 <= self.small_blob_margin_m < 1, "small_blob_margin_m", "use 0 .. 1 m, e.g. 0.35")
        need(0 <= self.structure_point_m < 0.5, "structure_point_m", "use 0 (off) .. 0.5 m, e.g. 0.07")
        need(0 <= self.wall_margin_m < 1, "wall_margin_m", "use 0 .. 1 m, e.g. 0.15")
        need(0 <= self.fuse_window_s < 1, "fuse_window_s", "use 0 .. 1 s")
        for n in ("camera_max_range_m", "camera_base_std_m", "legs_jump_m", "legs_max_range_m", "legs_max_pair_m",
                  "legs_pair_std_m", "legs_lone_std_m", "fuse_gate_chi2", "accel_noise_mps2", "gate_chi2",
                  "tentative_timeout_s", "merge_m", "merge_s", "max_coast_s", "max_position_std_m", "pose_max_age_s",
                  "car_person_radius_m", "car_doorway_depth_m", "car_exit_speed_mps", "car_max_view_m",
                  "car_view_half_angle_rad", "align_prior_xy_m", "align_prior_yaw_rad"):
            pos(n)
        need(self.camera_quad_coeff >= 0, "camera_quad_coeff", "use a non-negative number")
        need(0 <= self.birth_min_confidence <= 1, "birth_min_confidence", "use 0 .. 1")
        need(0 <= self.publish_min_confidence <= 1, "publish_min_confidence", "use 0 .. 1")
        need(0 < self.miss_decay_per_s <= 1, "miss_decay_per_s", "use 0 .. 1 (1 = never decay)")

    # -- views for the cores ---------------------------------------------------------------------------
    def model_path(self) -> Path:
        p = Path(self.model_dir)
        return p if p.is_absolute() else REPO / p

    def leg_params(self) -> LegParams:
        return LegParams(jump_m=self.legs_jump_m, min_points=self.legs_min_points, max_range_m=self.legs_max_range_m,
                         max_pair_m=self.legs_max_pair_m, min_leg_score=self.legs_min_score)

    def tracker_params(self) -> TrackerParams:
        return TrackerParams(accel_noise_mps2=self.accel_noise_mps2, gate_chi2=self.gate_chi2, confirm_hits=self.confirm_hits,
                             confirm_hits_near_structure=self.confirm_hits_near_structure,
                             tentative_timeout_s=self.tentative_timeout_s, merge_m=self.merge_m, merge_s=self.merge_s, max_coast_s=self.max_coast_s,
                             max_position_std_m=self.max_position_std_m, birth_min_confidence=self.birth_min_confidence,
                             fuse_gate_chi2=self.fuse_gate_chi2, miss_decay_per_s=self.miss_decay_per_s)

    def align_params(self) -> AlignParams:
        return AlignParams(prior_xy_m=self.align_prior_xy_m, prior_yaw_rad=self.align_prior_yaw_rad)

    def car_params(self) -> CarParams:
        return CarParams(person_radius_m=self.car_person_radius_m, doorway_depth_m=self.car_doorway_depth_m,
                         exit_speed_mps=self.car_exit_speed_mps, max_view_m=self.car_max_view_m,
                         view_half_angle_rad=self.car_view_half_angle_rad)
