# nav service parameters (services/nav/config.py documents every field).
# The simulated robot (deploy/sim/default.yaml) is a 0.6 m x 0.6 m square: circumscribed 0.42 m.
robot_radius_m: 0.42            # disc of the recoveries' clearance probes (the footprint's circumscribed radius)
robot_length_m: 0.6             # footprint for the local planner's and the safety stop's collision checks
robot_width_m: 0.6
footprint_margin_m: 0.05        # the local plan's first poses keep this from obstacle cell centres (5 cm cells)
safety_margin_m: 0.03           # the safety stop: the footprint 0.3 s ahead keeps this
reverse_margin_m: 0.08          # ... and this backing (behind the lidar's view only the map places walls)
person_clearance_m: 0.0         # ... and this from every tracked person, riders too (0: off; see services/nav/README.md)
seed: 0
initial_floor: ""               # with initial_location: where AMCL starts (else nav/initial_pose)
initial_location: ""
initial_sigma_xy_m: 0.2
initial_sigma_yaw_rad: 0.1
floor_switch_updates: 8          # AMCL updates without motion after a floor switch (ROS AMCL's nomotion update)

amcl:                           # odometry noise alphas fit the sim's 2-3 % slip (0.2 let the cloud drift 0.15 m)
  min_particles: 500
  max_particles: 3000
  alpha1: 0.05
  alpha2: 0.05
  alpha3: 0.05
  alpha4: 0.05
  laser_max_beams: 60
  sigma_hit_m: 0.15
  update_min_d_m: 0.2
  update_min_a_rad: 0.2
  # Augmented-MCL random injection off by default, as Nav2 (recovery_alpha_* = 0): with people
  # occluding beams the fast/slow likelihood ratio drops and injected particles pulled the estimate
  # across the floor in the GDC sim. Set e.g. 0.001 / 0.1 to recover from kidnapping.
  recovery_alpha_slow: 0.0
  recovery_alpha_fast: 0.0

global_costmap:                 # the whole floor; the planner's grid
  update_period_s: 0.2
  layers:                       # run in this order (Nav2 plugins)
    # unknown cells cost as walls (254): they are inflated, so paths keep clear of unmapped clutter
    - {name: static, type: static, lethal_threshold: 65, unknown_cost: 254}
    - {name: obstacle, type: obstacle, obstacle_max_range_m: 4.0, raytrace_max_range_m: 5.0, wall_tolerance_m: 0.15}
    - {name: inflation, type: inflation, inscribed_radius_m: 0.32, circumscribed_radius_m: 0.42, inflation_radius_m: 1.0, cost_scaling_factor: 4.0}

local_costmap:                  # rolling window around the robot; the TEB's obstacles
  width_m: 6.0
  height_m: 6.0
  layers:
    - {name: static, type: static, unknown_cost: 254}
    # every return is marked here (no wall tolerance): lidar hits are placed relative to the robot,
    # so near walls they show where the wall really is when the pose estimate is a few cm off
    - {name: obstacle, type: obstacle, obstacle_max_range_m: 3.5, raytrace_max_range_m: 4.0, wall_tolerance_m: 0.0}
    - {name: people, type: people, amplitude: 200.0, sigma_m: 0.45, sigma_side_m: 0.4, velocity_factor: 1.0, person_radius_m: 0.25}
    - {name: inflation, type: inflation, inscribed_radius_m: 0.32, circumscribed_radius_m: 0.42, inflation_radius_m: 0.8, cost_scaling_factor: 5.0}

planner:
  algorithm: dijkstra           # dijkstra (the paper's) | astar
  downsample: 2                 # plan on 10 cm cells (max-pooled costs)
  cost_factor: 3.0
  allow_unknown: false
  snap_radius_m: 0.5

teb:
  v_max_mps: 0.6
  v_back_max_mps: 0.15
  w_max_rps: 1.0
  acc_lim_mps2: 0.5
  acc_lim_w_rps2: 1.5
  dt_ref_s: 0.3
  min_poses: 5
  max_poses: 20
  circle_offsets_m: [0.15, -0.15]  # the 0.6 m square as two circles (TEB's footprint model)
  circle_radius_m: 0.34
  min_obstacle_dist_m: 0.05     # clearance of the circles' rims from obstacle cell centres (doors leave ~0.1)
  inflation_dist_m: 0.25
  min_people_dist_m: 1.0
  max_iterations: 6

recovery:
  stuck_timeout_s: 8.0
  stuck_distance_m: 0.15
  behaviors: [relocalize, clear_costmaps, rotate, back_up]   # relocalize: AMCL re-spread and settled standing still
  max_rounds: 2

controller:
  control_rate_hz: 10.0
  replan_period_s: 1.0
  local_goal_distance_m: 2.2
  goal_latch_m: 0.1             # within tolerance once: keep turning to the goal yaw unless 0.1 m farther
  people_slow_radius_m: 1.8
  people_speed_factor: 0.5
  elevator_speed_factor: 0.5
  precise_speed_factor: 0.5
  turn_in_place_factor: 0.8     # turns in place: at least this share of w_max (people and elevator factors slow driving only)
