# people_tracker defaults (fields: services/people_tracker/README.md, validated by config.py)
camera_enabled: true
model_dir: models/yolov3-tiny        # fetched by `make setup`; relative to the repository root
yolo_input_size: 416                 # 320 is faster, 416 sees farther
yolo_score_threshold: 0.3
yolo_nms_iou: 0.45
torch_threads: 1                     # 2 only where the detector has a core to itself
camera_max_rate_hz: 4.0              # detector at most 4 Hz (0: every frame); 10 Hz took a whole core under load
scan_max_rate_hz: 10.0               # tracking at most 10 Hz (0: every 20 Hz scan): 40 ms a scan
camera_core_fraction: 0.4
camera_body_offset_m: 0.12
camera_max_range_m: 8.0
camera_base_std_m: 0.08
camera_quad_coeff: 0.01
legs_enabled: true
legs_pair_std_m: 0.08
legs_lone_std_m: 0.15
fuse_window_s: 0.12
structure_near_m: 0.4
publish_min_confidence: 0.35
wall_filter: true
wall_occupied_threshold: 65
wall_margin_m: 0.15                  # a person centre is never this close to a wall cell
wall_unknown_is_wall: true           # unknown map cells filter like walls
carve_cars: true                     # elevator cars are free space for the filter (maps are made with closed doors)
structure_point_m: 0.07              # a leg segment whose returns lie this close to the map (walls, furniture, door lines) is structure
wall_align: true                     # align each scan to the map before the filter (the localizer is a few cm / ~1 deg off)
small_blob_cells: 20                 # occupied blobs this small (chair legs, posts) ...
small_blob_margin_m: 0.35            # ... drop detections within this of them
door_no_birth_m: 0.15                # no track starts on an elevator door line (panel edges, jambs)
pose_max_age_s: 0.5
legs:                                # core_legs.LegParams
  jump_m: 0.13
  min_points: 3
  max_range_m: 10.0
  max_pair_m: 0.55
  min_leg_score: 0.5
tracker:                             # core_tracker.TrackerParams
  fuse_gate_chi2: 9.2
  accel_noise_mps2: 1.5
  gate_chi2: 11.8
  confirm_hits: 3
  confirm_hits_near_structure: 6       # lidar-only tracks born near mapped structure need more hits (a camera hit: confirm_hits)
  tentative_timeout_s: 0.6
  merge_m: 0.4                         # two tracks this close for merge_s are one person (a lone leg and a pair, a camera offset)
  merge_s: 0.3                         # 1.0 left duplicates on 10-people crowds: precision 0.91 -> 0.96 (GDC legs), 0.91 -> 0.98 (office)
  max_coast_s: 2.5
  max_position_std_m: 1.2
  birth_min_confidence: 0.3
  miss_decay_per_s: 0.6
align:                               # core_scan_align.AlignParams
  prior_xy_m: 0.15
  prior_yaw_rad: 0.04
car:                                 # core_car_occupancy.CarParams
  person_radius_m: 0.3
  doorway_depth_m: 0.35
  exit_speed_mps: 0.25
  max_view_m: 6.0
  view_half_angle_rad: 1.0
lantern:                             # core_lantern.LanternParams: the hall lanterns in the camera frames
  enabled: true
  max_range_m: 7.0                     # farther, a lit glyph is under ~6 px and JPEG smears it
  min_arrow_px: 4.0                    # a glyph projected smaller than this is not read
  max_view_angle_rad: 1.2              # off the lantern's normal
  lit_threshold: 20.0                  # green (UP) / red (DOWN) excess of the glyph, 0..255 (unlit ~0, lit 45-200)
  occlusion_margin_m: 0.25             # depth this much nearer than the lantern hides it
  max_occluded_fraction: 0.25
  pose_tolerance_m: 0.05               # glyph searched this far around its projection ...
  pose_tolerance_rad: 0.02             # ... plus this heading error times the range
  max_rate_hz: 5.0                     # frames read per second at most (0: every frame)
