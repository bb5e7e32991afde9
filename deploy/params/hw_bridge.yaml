# hw_bridge node parameters (see services/hw_bridge/README.md)
cmd_timeout_s: 0.5        # watchdog: no cmd/vel for this long stops the base
max_linear_mps: 1.0       # cmd/vel clamped to the base's limits (counted as dropped.cmd_clamped)
max_angular_rps: 1.5
real_time_factor: 1.0     # 0 = as fast as the machine can
clock_rate_hz: 50.0
truth_rate_hz: 10.0
max_step_lag_s: 0.5
publish_rgbd: true
publish_truth: true
