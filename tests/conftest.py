"""Shared test helpers: free loopback ports, lab_config files in tmp, bounded waits."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(predicate: Callable[[], object], timeout_s: float, what: str, period_s: float = 0.02) -> object:
    """Poll `predicate` until it returns something truthy; fail the test naming `what` on timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(period_s)


def stop_process(proc: subprocess.Popen, timeout_s: float = 15.0) -> None:
    """SIGTERM, then SIGKILL if it does not exit in time."""
    proc.terminate()
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def write_lab_config(
    directory: Path, services: str, *, lab_id: str = "test", port: int | None = None, launcher: str = ""
) -> Path:
    port = port or free_port()
    path = directory / "lab.toml"
    path.write_text(
        f"""
[lab]
lab_id = "{lab_id}"
runs_dir = "{directory / "runs"}"

[bus]
hub_endpoint = "tcp/127.0.0.1:{port}"

[launcher]
heartbeat_timeout_s = 2.0
restart_backoff_initial_s = 0.1
stop_timeout_s = 5.0
status_period_s = 0.2
{launcher}

{services}
"""
    )
    return path


@pytest.fixture
def lab_dir(tmp_path: Path) -> Path:
    return tmp_path
