# hw_bridge on a real robot (no simulator): `python -m services.hw_bridge --config
# deploy/params/hw_bridge_robot.yaml --robot r1 --endpoint tcp/127.0.0.1:7447`. Edit each device's
# endpoint to the robot's wiring (services/hw_bridge/README.md, "Real devices"). Only verified
# against the emulators (deploy/params/hw_bridge_emulated.yaml): no physical device was at hand.
cmd_timeout_s: 0.5
publish_rgbd: true
publish_truth: false
devices:
  lidar: {driver: hokuyo_scip, host: 192.168.0.10, port: 10940, mount: [0.20, 0.0, 0.0]}
  # lidar: {driver: rplidar, port: /dev/rplidar, baudrate: 115200, mode: express}
  barometer: {driver: bmp280, bus: 1, address: 0x76, osrs_p: 16, osrs_t: 2, iir: 16, standby_ms: 0.5}
  camera: {driver: realsense, width: 640, height: 480, fps: 15, mount: [0.10, 0.0, 0.0], mount_height_m: 1.0}
  base: {driver: kobuki, port: /dev/kobuki}
