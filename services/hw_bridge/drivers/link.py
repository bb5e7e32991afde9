"""What every device driver shares: a link that connects, reads, notices silence and faults,
reconnects with backoff, counts what went wrong and reports it as a ``DeviceHealth``.

``StreamDriver`` runs the link on its own thread (lidars, base, camera: they stream); a subclass
gives ``_open()`` (the transport) and ``_session(transport)`` (configure the device, then read
until an error), and hands each reading to ``_deliver``. ``read(now_ns)`` returns the newest
reading once (the ``devices.Lidar`` / ``Camera`` / ``Base`` protocols), so the bridge never
blocks on a device. No exception of a device reaches the bridge: a driver's thread catches the
transport's and the codec's errors (``DeviceError``, ``OSError``, ``ValueError``), records them
and reconnects.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from shared.msgs import DeviceHealth

log = logging.getLogger("liftnav.hw_bridge.drivers")


class DeviceError(Exception):
    """A device that answers wrongly or not at all (the message names device and cause)."""


class DeviceTimeout(DeviceError):
    """No complete reading within the driver's ``timeout_s``."""


class LinkStats:
    """The counters behind ``DeviceHealth`` (the thread writes, the bridge reads)."""

    def __init__(self, role: str, driver: str, endpoint: str, now_s=time.monotonic) -> None:
        self.role, self.driver, self.endpoint = role, driver, endpoint
        self.now_s = (
            now_s  # the deployment's clock: a device fed by a slowed simulator is not silent
        )
        self.state = "connecting"
        self.connects = self.readings = self.malformed = self.timeouts = 0
        self.last_error = ""
        self.info = ""
        self.last_reading_s: float | None = None
        self.connected_s: float | None = None
        self._said = ""

    def connected(self, info: str = "") -> None:
        self.connects += 1
        self.state = "connected"
        self.connected_s = self.now_s()
        if info:
            self.info = info
        log.info(
            "%s: %s connected at %s%s%s",
            self.role,
            self.driver,
            self.endpoint,
            " (reconnect)" if self.connects > 1 else "",
            f" [{info}]" if info else "",
        )
        self._said = ""

    def failed(self, exc: BaseException) -> None:
        msg = f"{type(exc).__name__}: {exc}" if not isinstance(exc, DeviceError) else str(exc)
        self.last_error = msg[:160]
        if isinstance(exc, DeviceTimeout):
            self.timeouts += 1
        was = self.state
        self.state = "disconnected"
        if was == "connected" or msg != self._said:  # one line per outage, not one per retry
            log.warning("%s: %s at %s lost: %s", self.role, self.driver, self.endpoint, msg)
            self._said = msg

    def malformed_packet(self, what: str) -> None:
        self.malformed += 1
        if self.malformed == 1 or self.malformed % 100 == 0:
            log.warning("%s: malformed %s (%d so far)", self.role, what, self.malformed)

    def reading(self) -> None:
        self.readings += 1
        self.last_reading_s = self.now_s()

    def health(self, stale_s: float) -> DeviceHealth:
        now = self.now_s()
        age = -1.0 if self.last_reading_s is None else now - self.last_reading_s
        state = self.state
        since = max(
            self.last_reading_s or -1e18, self.connected_s or -1e18
        )  # a fresh connection has time for its first
        if state == "connected" and now - since > stale_s:
            state = "stale"
        return DeviceHealth(
            driver=self.driver,
            endpoint=self.endpoint,
            state=state,
            connects=self.connects,  # type: ignore[arg-type]
            readings=self.readings,
            malformed=self.malformed,
            timeouts=self.timeouts,
            last_error=self.last_error,
            age_s=round(age, 3),
            info=self.info,
        )


class StreamDriver:
    """A device on its own thread: connect, run a session, and on any failure reconnect."""

    role = "device"
    driver = "?"

    def __init__(
        self,
        endpoint: str,
        rate_hz: float,
        timeout_s: float = 0.5,
        backoff_s: tuple[float, float] = (0.1, 1.0),
        clock=None,
    ) -> None:
        self.rate_hz = rate_hz
        self.timeout_s = timeout_s
        self.backoff_s = backoff_s
        self._clock = clock
        self.stats = LinkStats(self.role, self.driver, endpoint, self.now_s)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._latest: Any = None
        self._fresh = False
        self._thread: threading.Thread | None = None
        self._transport: Any = None

    # -- the bridge's side ------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._run, name=f"{self.role}-{self.driver}", daemon=True
            )
            self._thread.start()

    def read(self, now_ns: int) -> Any:
        with self._lock:
            if not self._fresh:
                return None
            self._fresh = False
            return self._latest

    def health(self):
        return self.stats.health(max(self.timeout_s, 2.0 / self.rate_hz))

    def close(self) -> None:
        """Stop the thread (it closes its transport: reads time out within 0.1 s)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._close_transport()

    # -- the thread -------------------------------------------------------------------------------
    def _deliver(self, msg: Any) -> None:
        with self._lock:
            self._latest, self._fresh = msg, True
        self.stats.reading()

    def _run(self) -> None:
        delay = self.backoff_s[0]
        while not self._stop.is_set():
            before = self.stats.readings
            try:
                self._transport = self._open()
                self._session(self._transport)
            except (DeviceError, OSError, ValueError, EOFError) as exc:
                if not self._stop.is_set():
                    self.stats.failed(exc)
            finally:
                self._close_transport()
            if self._stop.is_set():
                break
            delay = (
                self.backoff_s[0]
                if self.stats.readings > before
                else min(delay * 2.0, self.backoff_s[1])
            )
            self._stop.wait(delay)

    def _close_transport(self) -> None:
        t, self._transport = self._transport, None
        if t is not None:
            try:
                t.close()
            except OSError as exc:
                log.debug("%s: closing the transport: %s", self.role, exc)
        self._on_closed()

    def _on_closed(self) -> None:
        """Subclass hook: forget per-connection state."""

    def now_s(self) -> float:
        """The deployment's clock [s] (wall on a robot, sim time in the simulator): silence is
        judged on it, so a device fed by a simulator running slower is not taken for dead."""
        return self._clock.now_ns() * 1e-9 if self._clock is not None else time.monotonic()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def _open(self) -> Any:  # pragma: no cover - subclasses
        raise NotImplementedError

    def _session(self, transport: Any) -> None:  # pragma: no cover - subclasses
        raise NotImplementedError
