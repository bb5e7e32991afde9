# The simulated robot with every real device driver talking to an emulator of its device
# (`liftnav up emulated`; `liftnav demo --devices emulated` runs this file with its own vars):
# hw_bridge runs deploy/params/hw_bridge_emulated.yaml -- a Hokuyo SCIP 2.0 server on loopback
# TCP, a Kobuki on a pseudo-terminal, a BMP280 register map behind the smbus2 seam and a
# RealSense stand-in, all driven by the simulator -- so the drivers a robot runs
# (services/hw_bridge/drivers/) are the ones exercised. `liftnav sim unplug --device lidar
# --for-s 5` pulls a device mid-run. Otherwise as deploy/sim.yaml; run state in runs/emulated/.
#
# To add a service, add one entry under `programs`:
#   - service: <name>          # python -m services.<name> --config deploy/params/<name>.yaml
#                              #   --endpoint <endpoint>, and from services/<name>/spec.py:
#                              #   --robot <robot> (per-robot services), --building <building>
#                              #   (services that read it), --use-sim-time (when set below)
#     per_robot: false         # one program, not one per robot (default: the spec's)
#     autorestart: true        # supervisord restarts it when it crashes (default true)
#     args: [--flag, value]    # extra arguments; placeholders {endpoint} {building} {robot}
#                              #   {run_dir} {root} {name} and the names under `vars`
name: emulated
root: ..                                    # programs run in the repository root
endpoint: tcp/127.0.0.1:7447
building: data/gdc/building.yaml            # relative to root (two real floors, BSD, see data/gdc)
robots: [r1]
use_sim_time: true                          # every service follows the simulator's clock
vars:                                       # `liftnav up --var start=3:414a` overrides one
  sim: deploy/sim/gdc.yaml                  # the simulation file (people, sensors, start)
  start_floor: "2"                          # where the robot starts: the monitor's floor ...
  start: "2:elevator_east_front"            # ... and nav's initial pose
  camera: true                              # people_tracker runs YOLOv3-tiny on the camera
  recordings: "{run_dir}/recordings"
programs:
  - name: router
    command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint}"
    priority: 10                            # started first
  - service: recorder
    per_robot: false
    args: [--output-dir, "{recordings}"]
    priority: 20
  - service: hw_bridge                      # the simulator, with the real drivers on emulated devices
    config: deploy/params/hw_bridge_emulated.yaml
    args: [--sim, "{sim}"]
    priority: 30
  - service: map_mux                        # one per building, serves every robot
    args: [--robots, "{robots}"]             # (only the deployment's: others are ignored)
    priority: 40
  - service: elevator_monitor
    args: [--initial-floor, "{start_floor}", --state-dir, "{run_dir}/state"]
    priority: 50
  - service: people_tracker
    args: [--set, "camera_enabled={camera}"]
    priority: 50
  - service: nav
    args: [--initial-pose, "{start}"]
    priority: 60
  - service: task_planner                   # then: liftnav mission --to 3:414a
    args: [--robots, "{robots}"]             # claims of other robots are ignored
    priority: 70
