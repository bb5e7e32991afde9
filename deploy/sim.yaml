# The simulated deployment: `liftnav up sim` (or just `liftnav up`) starts every program below
# under supervisord; `liftnav status` shows them and their Health; `liftnav down` stops them.
# Run state (generated supervisord.conf, logs, recordings) goes to runs/sim/ (gitignored).
#
# To add a service, add one entry under `programs`:
#   - service: <name>          # runs python -m services.<name> --config deploy/params/<name>.yaml
#                              #      --robot <robot> --endpoint <endpoint> [--building ...] [--use-sim-time]
#     needs_building: true     # pass --building <building> (default false)
#     per_robot: true          # one program per robot, named <name>_<robot> (default true)
#     autorestart: true        # supervisord restarts it when it exits (default true)
#     args: [--flag, value]    # extra arguments; placeholders {endpoint} {building} {robot} {run_dir} {root} {name}
name: sim
root: ..                                    # programs run in the repository root
endpoint: tcp/127.0.0.1:7447
building: data/gdc/building.yaml          # relative to root (two real floors, BSD, see data/gdc)
robots: [r1]
use_sim_time: true                          # every service follows the simulator's clock
programs:
  - name: router
    command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint}"
    priority: 10                            # started first
  - service: recorder
    per_robot: false
    args: [--output-dir, "{run_dir}/recordings"]
    priority: 20
  - service: hw_bridge                      # the simulator (no hardware): sensors, truth, clock
    needs_building: true
    args: [--sim, deploy/sim/gdc.yaml]
    priority: 30
  - service: map_mux                        # one per building, serves every robot
    needs_building: true
    per_robot: false
    priority: 40
  - service: elevator_monitor
    needs_building: true
    args: [--initial-floor, "2"]
    priority: 50
  - service: people_tracker
    needs_building: true
    priority: 50
  - service: nav
    needs_building: true
    args: [--initial-pose, "2:elevator_east_front"]
    priority: 60
  - service: task_planner                   # then: liftnav mission --to 3:414a
    needs_building: true
    priority: 70
