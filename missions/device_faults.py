"""Unplugging emulated devices during a running mission, and what the robot did about it
(``liftnav demo --devices emulated --unplug lidar@60+5``).

For each fault ``DEVICE@AT_S+FOR_S``: AT_S seconds after ``start()`` the device is unplugged
(DevicePlug on ``liftnav/sim/device/<robot>``) and FOR_S seconds later plugged back. Measured on
the bus, in wall time: how long until the bridge's Health shows the device not connected
(``health_latency_s``), how long after the replug until it shows it connected again
(``reconnect_s``), how long after the unplug the robot first stood still (``stopped_after_s``,
true speed under 0.02 m/s and 0.05 rad/s), and its largest true speed from ``SETTLE_S`` after the
unplug until the replug (``max_speed_while_gone_mps``, ``max_turn_while_gone_rps``: nav holds it
still while the lidar is gone).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from shared import keys
from shared.bus import Bus
from shared.codec import DecodeError, decode
from shared.msgs import DevicePlug, Health, RobotTruth

ROLES = ("lidar", "camera", "barometer", "base")
# nav stops when its newest scan is 1.5 s old (core_freshness.scan_stop_s), and braking from
# 0.6 m/s at 1 m/s^2 takes 0.6 s more: from then on the robot must stand
SETTLE_S = 2.1


@dataclass
class Fault:
    device: str
    at_s: float
    for_s: float
    unplugged_at: float | None = None
    replugged_at: float | None = None
    seen_down_at: float | None = None
    seen_up_at: float | None = None
    max_speed_mps: float = 0.0
    max_turn_rps: float = 0.0
    stopped_at: float | None = None
    states: list[str] = field(default_factory=list)

    def report(self) -> dict:
        def d(a, b):
            return round(b - a, 3) if a is not None and b is not None else None

        return {
            "device": self.device,
            "at_s": self.at_s,
            "for_s": self.for_s,
            "health_latency_s": d(self.unplugged_at, self.seen_down_at),
            "reconnect_s": d(self.replugged_at, self.seen_up_at),
            "stopped_after_s": d(self.unplugged_at, self.stopped_at),
            "max_speed_while_gone_mps": round(self.max_speed_mps, 3),
            "max_turn_while_gone_rps": round(self.max_turn_rps, 3),
            "states_seen": self.states,
        }


def parse_fault(spec: str) -> Fault:
    """``DEVICE@AT_S+FOR_S``, e.g. ``lidar@60+5``; ValueError names what is wrong."""
    dev, _, rest = spec.partition("@")
    at, _, dur = rest.partition("+")
    if dev not in ROLES:
        raise ValueError(f"--unplug {spec}: device must be one of {', '.join(ROLES)}")
    try:
        at_s, for_s = float(at), float(dur or 5.0)
    except ValueError:
        raise ValueError(f"--unplug {spec}: expected DEVICE@AT_S+FOR_S, e.g. lidar@60+5") from None
    if at_s < 0 or for_s <= 0:
        raise ValueError(f"--unplug {spec}: AT_S must be >= 0 and FOR_S > 0")
    return Fault(dev, at_s, for_s)


class FaultScript:
    def __init__(self, bus: Bus, robot: str, faults: list[Fault]) -> None:
        self.bus, self.robot, self.faults = bus, robot, sorted(faults, key=lambda f: f.at_s)
        self._stop = threading.Event()
        self._subs = []
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._subs = [
            self.bus.subscribe(keys.health("hw_bridge", self.robot), self._on_health),
            self.bus.subscribe(keys.truth_robot(self.robot), self._on_truth),
        ]
        self._thread = threading.Thread(target=self._run, name="fault-script", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        events = sorted(
            [(f.at_s, f, False) for f in self.faults]
            + [(f.at_s + f.for_s, f, True) for f in self.faults],
            key=lambda e: e[0],
        )
        for at, f, plugged in events:
            if self._stop.wait(max(0.0, t0 + at - time.monotonic())):
                return
            self.bus.publish(
                keys.sim_device_plug(self.robot), DevicePlug(device=f.device, plugged=plugged)
            )
            if plugged:
                f.replugged_at = time.monotonic()
            else:
                f.unplugged_at = time.monotonic()

    def _on_health(self, key: str, payload: bytes) -> None:
        try:
            h = decode(payload, Health, key)
        except DecodeError:
            return
        now = time.monotonic()
        for f in self.faults:
            dh = h.devices.get(f.device)
            if dh is None or f.unplugged_at is None:
                continue
            if not f.states or f.states[-1] != dh.state:
                f.states.append(dh.state)
            if f.seen_down_at is None and dh.state != "connected":
                f.seen_down_at = now
            if f.replugged_at is not None and f.seen_up_at is None and dh.state == "connected":
                f.seen_up_at = now

    def _on_truth(self, key: str, payload: bytes) -> None:
        try:
            t = decode(payload, RobotTruth, key)
        except DecodeError:
            return
        now = time.monotonic()
        for f in self.faults:
            if f.unplugged_at is None or f.replugged_at is not None:
                continue
            still = abs(t.linear_mps) < 0.02 and abs(t.angular_rps) < 0.05
            if still and f.stopped_at is None:
                f.stopped_at = now
            if now - f.unplugged_at > SETTLE_S:
                f.max_speed_mps = max(f.max_speed_mps, abs(t.linear_mps))
                f.max_turn_rps = max(f.max_turn_rps, abs(t.angular_rps))

    def close(self) -> list[dict]:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        for s in self._subs:
            s.close()
        return [f.report() for f in self.faults]
