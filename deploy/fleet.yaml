# A fleet laid out as in a building: `liftnav up fleet` (then `liftnav status fleet`,
# `liftnav down fleet`). One building host (its router, map_mux, the recorder of building keys,
# the simulator standing for the building and the robots' devices) and one host per robot (its
# own router linked to the building's, its own services and recorder). On one machine each
# host binds its own loopback address, so all traffic between hosts goes through zenoh's router
# mesh as it would between machines (the format: shared/fleet_deploy.py).
#
# A robot's link to the building goes through its `link` program (a TCP relay standing for the
# robot's Wi-Fi): `python -m supervisor.supervisorctl -c runs/fleet/supervisord.conf stop r1:link`
# cuts it (the robot drives on with its own router, services and sensors), `start r1:link`
# brings it back. On real machines drop `link` and connect the router to {building_endpoint}.
name: fleet
root: ..
building: data/gdc/building.yaml
robots: {count: 3}                          # r1, r2, r3 on 127.0.0.3, 127.0.0.4, 127.0.0.5
port: 7450                                  # every host's router: <address>:7450 (link: 7451)
use_sim_time: true                          # every service follows the simulator's clock
security: true                              # mutual TLS links, credentials, access rules
vars:
  sim: deploy/sim/gdc.yaml
  starts: "2:elevator_east_front,2:200,2:302"   # one per robot (the demo writes its own)
  camera: false                             # lidar-only people tracking (a fleet on 2 cores)
  rtf: auto                                 # sim speed: auto (the largest sustained) or a factor
  recordings: "{run_dir}/recordings"
hosts:
  building:
    address: 127.0.0.2
    programs:
      - name: router
        command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint}"
        priority: 10
      - service: recorder                   # the building's keys: claims, calls, building maps
        args: [--output-dir, "{recordings}/building", --key-expr, "liftnav/building/**"]
        priority: 20
      - service: hw_bridge                  # one world, every robot; each robot's devices via its router
        args: [--sim, "{sim}", --robots, "{robots}", --robot-endpoints, "{robot_endpoints}",
               --starts, "{starts}", --rtf, "{rtf}", --set, real_time_factor=0.3,
               --set, clock_rate_hz=20, --state-dir, "{run_dir}/state"]
        priority: 40
      - service: map_mux                    # one for the building, every robot's map
        args: [--robots, "{robots}"]
        priority: 40
  robot:
    address: 127.0.0.3                      # the first robot's host; the n-th robot's is +n
    # {robot}, {start} (its entry of `starts`) and {start_floor} are this host's robot's
    programs:
      - name: link
        command: "{python} -m shared.link_relay --listen {link_endpoint} --to {building_endpoint}"
        priority: 5
      - name: router
        command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint} --connect {link_endpoint}"
        priority: 10
      - service: recorder                   # this robot's own keys
        args: [--output-dir, "{recordings}/{robot}", --key-expr, "liftnav/{robot}/**"]
        priority: 20
      - service: elevator_monitor
        args: [--initial-floor, "{start_floor}", --state-dir, "{run_dir}/state"]
        priority: 50
      - service: people_tracker
        args: [--set, "camera_enabled={camera}"]
        priority: 50
      - service: nav
        args: [--initial-pose, "{start}", --state-dir, "{run_dir}/state"]
        priority: 60
      - service: task_planner
        args: [--state-dir, "{run_dir}/state", --robots, "{robots}"]
        priority: 70
