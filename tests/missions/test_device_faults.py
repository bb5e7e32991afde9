"""The unplug script of ``liftnav demo --devices emulated --unplug``: what it measures of the
robot while a device is gone (InMemoryBus, scripted truth)."""

from __future__ import annotations

import re
import time

import pytest

from missions.device_faults import SETTLE_S, Fault, FaultScript, parse_fault
from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode
from shared.msgs import DevicePlug, Header, Pose2D, RobotTruth


def _truth(v: float) -> RobotTruth:
    return RobotTruth(
        header=Header(stamp_ns=1, robot="r1"), floor_id="1", pose=Pose2D(0, 0, 0), linear_mps=v
    )


def test_the_robot_stopping_and_moving_again_while_the_lidar_is_gone_is_measured() -> None:
    net = InMemoryBus.Network()
    bus, sim = InMemoryBus(net), InMemoryBus(net)
    plugs: list[bool] = []
    sim.subscribe(
        keys.sim_device_plug("r1"), lambda k, p: plugs.append(decode(p, DevicePlug).plugged)
    )
    script = FaultScript(bus, "r1", [Fault("lidar", 0.0, SETTLE_S + 1.0)])
    t0 = time.monotonic()
    script.start()
    for at, v in ((0.3, 0.5), (0.8, 0.0), (SETTLE_S + 0.4, 0.25), (SETTLE_S + 0.6, 0.0)):
        time.sleep(max(0.0, t0 + at - time.monotonic()))
        sim.publish(keys.truth_robot("r1"), _truth(v))
    time.sleep(max(0.0, t0 + SETTLE_S + 1.3 - time.monotonic()))
    (report,) = script.close()
    assert plugs == [False, True]
    assert 0.7 <= report["stopped_after_s"] <= 1.0
    assert report["max_speed_while_gone_mps"] == 0.25  # the 0.5 before SETTLE_S is nav braking


def test_a_fault_spec_names_what_is_wrong() -> None:
    assert parse_fault("lidar@60+5") == Fault("lidar", 60.0, 5.0)
    assert parse_fault("base@10") == Fault("base", 10.0, 5.0)  # FOR_S defaults to 5
    for bad in ("sonar@1+1", "lidar@-1+5", "lidar@soon+5"):
        with pytest.raises(ValueError, match=re.escape(f"--unplug {bad}: ")):
            parse_fault(bad)
