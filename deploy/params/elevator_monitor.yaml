# elevator_monitor defaults (see services/elevator_monitor/README.md for every field)
door:                         # door state from the lidar (paper eqs. 1-5; core_door.DoorParams)
  robot_width_m: 0.5          # w_r of sigma = 1.2 w_r / w_d
  door_thickness_m: 0.15      # eq. (4)
  max_range_m: 6.0            # doors farther than this are not in view
  max_occluded_fraction: 0.3  # more of the door hidden (and gamma <= sigma): unknown
  gamma_weighting: rays       # rays (the paper) or width
debounce_scans: 2             # k scans must agree before the state changes
watch_other_doors: true       # one DoorState per door in range per scan (the watched one first)
max_pose_age_s: 1.0
floor:                        # floor state from the barometer (core_floor.FloorParams)
  noise_pa: 3.0
  slope_window_s: 2.5
  moving_rate_pa_s: 5.0
  stable_rate_pa_s: 2.5
  stable_s: 0.5
  spread_pa: 0.6              # 1-sigma uncertainty of Pa per storey (refined online from confirmed rides)
  calibration_pressure_pa: 101325.0  # absolute pressure of the calibration (air density ~ p)
  transient_pa: 12.0          # largest single HVAC / door pressure transient
  min_posterior: 0.999        # confirm a floor only at this posterior; else keep weighing, then refuse
  door_settle_s: 1.0          # the door's own pressure pulse: not evidence
  min_evidence_s: 0.5
  door_free_s: 6.0            # still this long with the door hidden by people: decide without it
  baseline_window_s: 600.0
  max_residual_floors: 0.5    # hard cap, whatever the posterior
  untrusted_phases: [ride]    # task phases whose floor_id is not an anchor
initial_floor: ""             # the floor the robot starts on ("" = unknown until the planner says)
pressure_per_floor_pa: null   # null: calibration_file, else the building's prior, else 48
calibration_file: ""          # written by `liftnav elevator calibrate LOG.mcap --write FILE`
startup_wait_s: 1.0
