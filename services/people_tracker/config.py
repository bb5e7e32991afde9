"""people_tracker parameters (``deploy/params/people_tracker.yaml``), validated on load."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from services.people_tracker.core_car_occupancy import CarParams
from services.people_tracker.core_lantern import LanternParams
from services.people_tracker.core_legs import LegParams
from services.people_tracker.core_scan_align import AlignParams
from services.people_tracker.core_tracker import TrackerParams
from shared.config import check_units
from shared.config import need as _need

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class PeopleTrackerConfig:
    # camera detector
    camera_enabled: bool = True
    model_dir: str = "models/yolov3-tiny"  # relative to the repository root unless absolute
    yolo_input_size: int = 416  # 320 or 416 (any multiple of 32)
    yolo_score_threshold: float = 0.3
    yolo_nms_iou: float = 0.45
    torch_threads: int = 1  # a second thread spins while it waits on a shared CPU
    camera_max_rate_hz: float = (
        4.0  # run the detector at most this often (0: every frame); bounds its CPU share
    )
    camera_core_fraction: float = 0.4  # share of the box (w and h) whose depths are used
    camera_body_offset_m: float = 0.12  # body centre behind the visible surface
    camera_max_range_m: float = 8.0
    camera_base_std_m: float = 0.08
    camera_quad_coeff: float = 0.01  # depth std grows by this * range^2 [m/m^2]
    # lidar leg detector
    legs_enabled: bool = True
    scan_max_rate_hz: float = 10.0  # track at most this often (0: every scan); bounds its CPU share
    legs_pair_std_m: float = 0.08
    legs_lone_std_m: float = 0.15
    # fusion and tracking
    fuse_window_s: float = 0.12  # camera and legs within this are fused into one detection
    structure_near_m: float = 0.4
    publish_min_confidence: float = 0.35  # confirmed tracks below this are kept but not published
    wall_filter: bool = True
    wall_occupied_threshold: int = 65  # grid cells >= this are walls
    wall_margin_m: float = 0.15  # detections closer than this to a wall cell are dropped
    wall_unknown_is_wall: bool = True  # unknown map cells (-1) filter like walls
    carve_cars: bool = (
        True  # the elevator cars are free space for the wall filter (maps show closed doors)
    )
    structure_point_m: float = (
        0.07  # a scan return this close to a mapped wall cell / door line is structure (0 = off)
    )
    wall_align: bool = True  # align each scan to the static map before the wall filter (core_align)
    small_blob_cells: int = 20  # occupied blobs this small (chair legs, posts) ...
    small_blob_margin_m: float = 0.35  # ... drop detections within this of them
    door_no_birth_m: float = 0.15  # no track starts this close to an elevator door line (0 = off)
    pose_max_age_s: float = 0.5  # a detection is placed only with a pose this close in time
    # the cores' params
    legs: LegParams = LegParams()
    tracker: TrackerParams = TrackerParams()
    align: AlignParams = AlignParams()
    car: CarParams = CarParams()
    lantern: LanternParams = LanternParams()

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, fix: str) -> None:
            _need(ok, "people_tracker", name, _field(self, name), fix)

        check_units(self, "people_tracker")
        for section in (self.legs, self.tracker, self.align, self.car, self.lantern):
            check_units(section, "people_tracker")
        need(
            self.yolo_input_size >= 64 and self.yolo_input_size % 32 == 0,
            "yolo_input_size",
            "a multiple of 32, e.g. 320 or 416",
        )
        need(0 < self.yolo_score_threshold < 1, "yolo_score_threshold", "use 0 .. 1, e.g. 0.3")
        need(0 < self.yolo_nms_iou < 1, "yolo_nms_iou", "use 0 .. 1, e.g. 0.45")
        need(1 <= self.torch_threads <= 64, "torch_threads", "use 1 .. 64, e.g. 1")
        need(0 < self.camera_core_fraction <= 1, "camera_core_fraction", "use 0 .. 1, e.g. 0.4")
        need(
            self.scan_max_rate_hz >= 0, "scan_max_rate_hz", "use 0 (every scan) or a rate, e.g. 10"
        )
        need(self.camera_body_offset_m < 0.5, "camera_body_offset_m", "use 0 .. 0.5 m")
        need(self.legs.min_points >= 2, "legs.min_points", "use at least 2")
        need(0 < self.legs.min_leg_score <= 1, "legs.min_leg_score", "use 0 .. 1")
        need(self.tracker.confirm_hits >= 1, "tracker.confirm_hits", "use at least 1")
        need(
            self.tracker.confirm_hits_near_structure >= 1,
            "tracker.confirm_hits_near_structure",
            "use at least 1 (= confirm_hits: no extra)",
        )
        need(self.structure_near_m < 2, "structure_near_m", "use 0 (off) .. 2 m, e.g. 0.4")
        need(0 <= self.wall_occupied_threshold <= 100, "wall_occupied_threshold", "use 0 .. 100")
        need(self.door_no_birth_m < 1, "door_no_birth_m", "use 0 .. 1 m (0 = off)")
        need(self.small_blob_cells >= 0, "small_blob_cells", "use 0 (off) or a cell count, e.g. 20")
        need(self.small_blob_margin_m < 1, "small_blob_margin_m", "use 0 .. 1 m, e.g. 0.35")
        need(self.structure_point_m < 0.5, "structure_point_m", "use 0 (off) .. 0.5 m, e.g. 0.07")
        need(self.wall_margin_m < 1, "wall_margin_m", "use 0 .. 1 m, e.g. 0.15")
        need(self.fuse_window_s < 1, "fuse_window_s", "use 0 .. 1 s")
        for name in (
            "camera_max_range_m",
            "camera_base_std_m",
            "legs_pair_std_m",
            "legs_lone_std_m",
            "tracker.gate_chi2",
            "tracker.fuse_gate_chi2",
            "tracker.max_coast_s",
            "pose_max_age_s",
            "car.person_radius_m",
            "car.max_view_m",
            "align.prior_xy_m",
            "align.prior_yaw_rad",
            "lantern.max_range_m",
            "lantern.min_arrow_px",
            "lantern.lit_threshold",
        ):
            need(_field(self, name) > 0, name, "use a positive number")
        need(
            0 <= self.lantern.max_occluded_fraction < 1,
            "lantern.max_occluded_fraction",
            "use 0 .. 1, e.g. 0.25",
        )
        need(self.camera_quad_coeff >= 0, "camera_quad_coeff", "use a non-negative number")
        for name in ("tracker.birth_min_confidence", "publish_min_confidence"):
            need(0 <= _field(self, name) <= 1, name, "use 0 .. 1")
        need(
            0 < self.tracker.miss_decay_per_s <= 1,
            "tracker.miss_decay_per_s",
            "use 0 .. 1 (1 = never decay)",
        )

    def model_path(self) -> Path:
        p = Path(self.model_dir)
        return p if p.is_absolute() else REPO / p


def _field(cfg: object, dotted: str) -> object:
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg
