"""Shared test fixtures: the repository's real data (data/gdc), free loopback ports, a real
router."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from shared.net import free_port, wait_port

REPO = Path(__file__).resolve().parents[1]
GDC = REPO / "data" / "gdc"
GDC_BUILDING = GDC / "building.yaml"


def wait_until(pred, timeout_s: float = 3.0, poll_s: float = 0.05) -> bool:
    """Whether ``pred()`` came true within ``timeout_s`` (polled every ``poll_s``)."""
    import time

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return False


@pytest.fixture
def gdc_building() -> Path:
    return GDC_BUILDING


@pytest.fixture
def router():
    """A real zenoh router process on a free loopback port; yields its endpoint."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "router", "--endpoint", endpoint],
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        wait_port(port, 15)
        yield endpoint
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
