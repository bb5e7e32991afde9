"""Loopback helpers for the commands, benches and tests that start their own routers: a free
port, an endpoint on it, waiting until something listens, waiting for a condition."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # the router's endpoint when a command is given none


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


def wait_port(port: int, timeout_s: float) -> None:
    """Return once something listens on 127.0.0.1:``port``; RuntimeError after ``timeout_s``."""
    if not wait_until(lambda: _listens(port), timeout_s):
        raise RuntimeError(f"nothing listens on 127.0.0.1:{port} after {timeout_s} s")


def _listens(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def wait_until(pred: Callable[[], object], timeout_s: float, step_s: float = 0.05) -> bool:
    """Poll ``pred`` until it is true (True) or ``timeout_s`` passes (False)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step_s)
    return False
