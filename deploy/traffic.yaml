# Router + recorder only: what `liftnav demo-traffic` brings up to record sample traffic.
name: traffic
root: ..
endpoint: tcp/127.0.0.1:7447
robots: [r1]
programs:
  - name: router
    command: "{liftnav} router --config deploy/zenoh/router.json5 --endpoint {endpoint}"
    priority: 10
  - service: recorder
    per_robot: false
    args: [--output-dir, "{run_dir}/recordings"]
