# hw_bridge with every real driver talking to its emulator (deploy/emulated.yaml, liftnav demo
# --devices emulated): the simulator drives a SCIP 2.0 server on loopback, a Kobuki on a
# pseudo-terminal, a BMP280 register map behind the smbus2 seam and a RealSense stand-in at the
# pyrealsense2 seam. A robot's own params look the same without `emulate: true` (and with its
# real host/port, serial port and I2C bus); see services/hw_bridge/README.md.
cmd_timeout_s: 0.5
real_time_factor: 1.0
clock_rate_hz: 50.0
truth_rate_hz: 10.0
max_step_lag_s: 0.5
publish_rgbd: true
publish_truth: true
devices:
  lidar: {driver: hokuyo_scip, host: 127.0.0.1, port: 0, rate_hz: 20.0, emulate: true}   # port 0: any free loopback port
  barometer: {driver: bmp280, bus: 1, address: 0x76, osrs_p: 16, osrs_t: 2, iir: 16, standby_ms: 0.5, emulate: true}
  camera: {driver: realsense, width: 320, height: 240, fps: 10, emulate: true}
  base: {driver: kobuki, rate_hz: 50.0, emulate: true}
