"""Health report every service publishes once a second."""

from __future__ import annotations

from typing import ClassVar, Literal

import msgspec

from shared.msgs.base import Message
from shared.msgs.rules import key_ids


class DeviceHealth(msgspec.Struct, frozen=True):
    """One device behind hw_bridge: its driver's link state and counters (empty for sim devices)."""

    driver: str = ""  # e.g. hokuyo_scip, rplidar, bmp280, kobuki, realsense
    endpoint: str = ""  # 192.168.0.10:10940, /dev/ttyUSB0, i2c-1@0x76
    state: Literal["connecting", "connected", "stale", "disconnected"] = "connecting"
    connects: int = 0  # successful connections (reconnects = connects - 1)
    readings: int = 0
    malformed: int = 0  # packets that failed their checksum or framing
    timeouts: int = 0  # connections given up for silence
    last_error: str = ""
    age_s: float = -1.0  # since the newest reading (-1: none yet)
    info: str = ""  # model / firmware as the device reports them


class Health(Message, frozen=True, tag="Health/1"):
    service: str = ""
    instance: str = ""
    status: Literal["ok", "degraded", "error", "starting"] = "ok"
    detail: str = ""
    uptime_s: float = 0.0
    cpu_fraction: float = 0.0  # share of one core since the last report
    rss_mb: float = 0.0
    msgs_in: dict[str, int] = {}
    msgs_out: dict[str, int] = {}
    decode_errors: dict[str, int] = {}
    dropped: dict[str, int] = {}
    loop_overruns: int = 0
    callback_errors: dict[
        str, int
    ] = {}  # exceptions raised by a key's callback (counted, not fatal)
    tick_errors: int = 0  # exceptions raised by the service's tick
    link: Literal["up", "down", "unknown"] = "unknown"  # the session's link to its router
    link_since_s: float = 0.0  # how long the link has been in that state
    link_outages: int = 0
    devices: dict[str, DeviceHealth] = {}  # hw_bridge: per device role (lidar, base, ...)

    RULES: ClassVar[tuple] = (*key_ids("service", "instance"),)
