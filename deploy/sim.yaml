# The simulated deployment: `liftnav up sim` (or just `liftnav up`) starts every program below
# under supervisord; `liftnav status` shows them and their Health; `liftnav down` stops them.
# Run state (generated supervisord.conf, logs, recordings) goes to runs/sim/ (gitignored).
# `liftnav demo` runs this same file with its own building, sim file and start (its `vars`).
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
name: sim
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
  - service: hw_bridge                      # the simulator (no hardware): sensors, truth, clock
    args: [--sim, "{sim}", --state-dir, "{run_dir}/state"]  # a restart keeps the world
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
  - service: nav                            # --state-dir: a restarted nav goes on from its last pose
    args: [--initial-pose, "{start}", --state-dir, "{run_dir}/state"]
    priority: 60
  - service: task_planner                   # then: liftnav mission --to 3:414a
    args: [--state-dir, "{run_dir}/state", --robots, "{robots}"]  # resumes its mission
    priority: 70
