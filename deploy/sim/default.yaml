# Default simulation (see services/hw_bridge/sim_config.py for every field).
seed: 7
start_time_s: 28800.0           # 08:00 of day 0
physics_dt_s: 0.02
robot:
  start: ""                     # floor:location or floor:x,y,yaw; "" = first location of the reference floor
  width_m: 0.6
  length_m: 0.6
  max_linear_mps: 1.0
  max_angular_rps: 1.5
  max_linear_accel_mps2: 1.0
  max_angular_accel_rps2: 3.0
people:
  per_floor: 4
  on_robot_floor: -1            # >= 0 overrides per_floor on the robot's floor
  speed_mps: [0.8, 1.4]
  pause_s: [3.0, 20.0]
  elevator_fraction: 0.03        # share of errands by elevator: 23 % of the people ride per 5 min (an office
                                # up-peak is 12-15 %); 0.1 (70 %) kept both cars stopping at every floor
  radius_m: 0.25
  stall_s: 5.0                 # no progress towards its current target this long: a person re-plans
elevators:
  speed_mps: 1.5
  accel_mps2: 1.0
  door_time_s: [2.0, 3.0]
  dwell_s: 6.0                 # held open after the last passer-by (hall-call dwell of 4-6 s is common)
  nudge_after_s: 25.0          # held open this long: the door closes slowly with a buzzer (nudging, 20-30 s typical)
  nudge_door_time_s: 7.0       # how long a nudging door takes to close
  direct_api: false
helper:
  enabled: true
  delay_s: [2.0, 8.0]
  near_m: 6.0
  always_present: true
lidar:
  fov_deg: 270.0
  beams: 1081
  rate_hz: 20.0
  min_range_m: 0.05
  max_range_m: 30.0
  noise_m: 0.01
  dropout: 0.005
  mount: [0.2, 0.0, 0.0]
odometry:
  rate_hz: 50.0
  slip_linear: 0.02
  slip_angular: 0.03
  drift_rps: 0.002
barometer:
  rate_hz: 20.0
  noise_pa: 4.0
  p0_pa: 101325.0
  weather_rate_std_pa_per_h: 16.0   # pressure tendency, Gauss-Markov: ~200 Pa drift per day
  weather_rate_tau_h: 3.0
  daily_amplitude_pa: 120.0
  door_transient_pa: 6.0
  door_transient_s: 1.0
  temperature_c: 21.0
camera:
  enabled: true
  rate_hz: 10.0
  width: 320
  height: 240
  hfov_deg: 60.0
  jpeg_quality: 80
