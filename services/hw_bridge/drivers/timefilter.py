"""Device time -> host time, as ``urg_node``'s time synchronisation does (URGCWrapper's
``getSynchronizedTime``): unwrap the device's wrapping tick counter into a continuous device
clock, keep an exponential moving average of (host receive time - device clock), and stamp each
reading with device clock + that offset. The stamps then keep the device's own spacing (no
receive jitter) while following the host clock; the offset absorbs the mean transport latency.

A persistent disagreement larger than ``reset_s`` (a device reboot or a host clock jump) restarts
the filter: ``reset_after`` readings in a row, so one late packet on a busy host does not.
Pure: host times are passed in.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class DeviceClock:
    wrap_bits: int = (
        24  # the counter's width (Hokuyo: 24-bit ms; Kobuki: 16-bit ms); 0 = never wraps
    )
    tick_s: float = 1e-3  # seconds per tick
    alpha: float = 0.01  # EMA weight of the newest offset (urg_node's default)
    reset_s: float = 0.1
    reset_after: int = 3
    _last_ticks: int | None = None
    _device_s: float = 0.0
    _offset_s: float = 0.0
    _count: int = 0
    _far: int = 0
    resets: int = 0

    def reset(self) -> None:
        self._last_ticks, self._device_s, self._offset_s, self._count, self._far = (
            None,
            0.0,
            0.0,
            0,
            0,
        )

    def map(self, ticks: int | float, host_ns: int) -> int:
        """Host-clock stamp [ns] of a reading the device stamped ``ticks``, received at
        ``host_ns``."""
        host_s = host_ns * 1e-9
        if self._last_ticks is not None:
            d = ticks - self._last_ticks
            if self.wrap_bits:
                d = int(d) & ((1 << self.wrap_bits) - 1)
            self._device_s += d * self.tick_s
        self._last_ticks = ticks
        cur = host_s - self._device_s
        if self._count == 0:
            self._offset_s = cur
        elif abs(cur - self._offset_s) > self.reset_s:
            self._far += 1
            if self._far >= self.reset_after:
                self.resets += 1
                self.reset()
                return self.map(ticks, host_ns)
        else:
            self._far = 0
            self._offset_s += self.alpha * (cur - self._offset_s)
        self._count += 1
        return int(round((self._device_s + self._offset_s) * 1e9))

    @property
    def offset_s(self) -> float:
        return self._offset_s
