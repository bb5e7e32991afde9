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
building: ../shared/data/gdc/building.yaml  # relative to root
robots: [r1]
use_sim_time: false
programs:
  - name: router
    command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint}"
    priority: 10                            # started first
  - service: recorder
    per_robot: false
    args: [--output-dir, "{run_dir}/recordings"]
