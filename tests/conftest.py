"""Shared test fixtures: the repository's real data (data/gdc), free loopback ports, a real router."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GDC = REPO / "data" / "gdc"
GDC_BUILDING = GDC / "building.yaml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def gdc_building() -> Path:
    return GDC_BUILDING


def _wait_port(port: int, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise RuntimeError(f"router did not listen on 127.0.0.1:{port} within {timeout_s} s")


@pytest.fixture
def router():
    """A real zenoh router process on a free loopback port; yields its endpoint."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    proc = subprocess.Popen([sys.executable, "-m", "shared.cli", "router", "--endpoint", endpoint], cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        _wait_port(port, 15)
        yield endpoint
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
