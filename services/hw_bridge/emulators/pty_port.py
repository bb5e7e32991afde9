"""A serial device on a pseudo-terminal: the driver opens ``path`` (a symlink to the pty's slave,
as udev makes ``/dev/rplidar`` or ``/dev/kobuki``) with pyserial; the emulator reads and writes
the master side. ``unplug()`` closes the master and removes the link (the driver's reads fail
with EIO, as when a USB adapter is pulled); ``plug()`` makes a new pty and points the link at it.

Writes never block the simulator: the master is non-blocking and bytes that do not fit the
kernel's pty buffer are dropped and counted (``dropped_bytes``), as a UART overruns.
"""

from __future__ import annotations

import errno
import logging
import os
import select
import threading
import tty
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger("liftnav.hw_bridge.emulators")


class PtyPort:
    def __init__(self, path: str | Path, on_bytes: Callable[[bytes], None]) -> None:
        self.path = Path(path)
        self.on_bytes = on_bytes
        self.plugged = False
        self.dropped_bytes = 0
        self._master: int | None = None
        self._slave: int | None = None
        self._lock = threading.Lock()

    def plug(self) -> None:
        if self.plugged:
            return
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".new")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.path)
        with self._lock:
            # the emulator keeps the slave open too: a master with no open slave reads EIO
            self._master, self._slave, self.plugged = master, slave, True
        threading.Thread(
            target=self._read, args=(master,), name=f"pty-{self.path.name}", daemon=True
        ).start()

    def unplug(self) -> None:
        with self._lock:
            m, s = self._master, self._slave
            self._master = self._slave = None
            self.plugged = False
        self.path.unlink(missing_ok=True)
        for fd in (m, s):
            if fd is not None:
                os.close(fd)

    close = unplug

    def write(self, data: bytes) -> None:
        with self._lock:
            m = self._master
            if m is None:
                return
            try:
                n = os.write(m, data)
            except BlockingIOError:
                n = 0
            except OSError as exc:
                if exc.errno != errno.EIO:
                    raise
                n = 0
        self.dropped_bytes += len(data) - n

    def _read(self, master: int) -> None:
        while True:
            with self._lock:
                if self._master != master:
                    return
            try:
                ready, _, _ = select.select([master], [], [], 0.1)
                if not ready:
                    continue
                data = os.read(master, 4096)
            except (OSError, ValueError):
                return  # closed by unplug
            if data:
                self.on_bytes(data)
