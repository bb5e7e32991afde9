"""hw_bridge's service spec: the devices (the building simulator when there is no hardware; with
no ``--building``, the real drivers the params' ``devices`` section names)."""

from __future__ import annotations

import dataclasses

from shared import keys
from shared.ports import Ports
from shared.service import Flag, ServiceSpec


def rtf_fields(value: str) -> dict:
    """``--rtf auto`` or ``--rtf 0.5`` as config fields (ValueError naming the fix)."""
    if str(value).strip().lower() == "auto":
        return {"auto_rtf": True}
    try:
        return {"real_time_factor": float(value)}
    except ValueError:
        raise ValueError(f"--rtf {value!r}: give a real-time factor (e.g. 0.5) or auto") from None


SPEC = ServiceSpec(
    name="hw_bridge",
    summary="hw_bridge: the building simulator and device bridge",
    config="services.hw_bridge.config:HwBridgeConfig",
    build="services.hw_bridge.sim_node:build",
    ports=Ports(
        subscribes=(
            keys.cmd_vel,
            keys.hri_request,
            keys.elevator_calls,
            keys.sim_device_plug,
            keys.health_all,
        ),
        publishes=(keys.scan, keys.odom, keys.pressure, keys.rgbd, keys.sim_clock, keys.truth_all),
    ),
    building="optional",  # none: a real robot, every device a real driver (robot_node)
    flags=(
        Flag("--sim", "simulation file", default="deploy/sim/default.yaml"),
        Flag("--seed", "override the sim file's seed", kind="int"),
        Flag(
            "--real-time-factor",
            "sim speed (0: as fast as the machine can)",
            field="real_time_factor",
            kind="float",
        ),
        Flag(
            "--state-dir", "folder of the world checkpoint: a restarted simulator goes on from it"
        ),
        Flag(
            "--rtf",
            "sim speed: a real-time factor, or `auto` (the largest this machine sustains)",
            to_fields=lambda v: rtf_fields(v),
        ),
        Flag(
            "--robots",
            "a fleet: robot ids, comma-separated (one world, each robot's devices on its own keys)",
        ),
        Flag(
            "--robot-endpoints",
            "with --robots: each robot's router endpoint, comma-separated (default: --endpoint)",
        ),
        Flag("--starts", "with --robots: each robot's start FLOOR:LOCATION, comma-separated"),
    ),
    period_s=lambda cfg: 0.0 if cfg.real_time_factor <= 0 else 0.01,
    tick_clock="wall",  # it makes sim time: it paces itself against the wall
)

# A real robot's bridge (no building, no simulator): the device streams and cmd/vel only.
ROBOT_SPEC = dataclasses.replace(
    SPEC,
    ports=Ports(
        subscribes=(keys.cmd_vel,), publishes=(keys.scan, keys.odom, keys.pressure, keys.rgbd)
    ),
)
