# task_planner parameters (services/task_planner/config.py documents every field)
boarding_policy: room_for_robot   # or empty_only, as the paper's experiment
robot_width_m: 0.6
robot_length_m: 0.6
call_timeout_s: 60.0
max_recalls: 6
ride_timeout_s: 90.0
let_out_s: 1.0
nav_retries: 4
call_all_cars: true               # call every car of the lobby; wait at another when ours is late or full
