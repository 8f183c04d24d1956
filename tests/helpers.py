"""Test helpers shared by the suite's modules: the repository and interpreter, bounded waits, lab_config files in
a test's folder, skips that CI turns into failures. Fixtures are in `conftest.py`; free ports and process starts
are `services.runtime.service_processes`'."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from services.runtime.bounded_wait import wait_until
from services.runtime.service_processes import free_port, lab_file_text

__all__ = [
    "CAMERA_SE2_TOLERANCE_M",
    "NO_SKIPS_ENV",
    "PYTHON",
    "REPO",
    "free_port",
    "needs",
    "wait_for",
    "write_lab_config",
]

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
#: how far the sim's true pose may be from the camera's, in SE(2) distance (0.5 m/rad): `pushlab bench localize`
#: p95 position 3 mm plus 0.5 x its yaw goal 0.01 rad. An executor stops on the camera's pose; a test that checks
#: the truth against the goal threshold allows this much beyond it.
CAMERA_SE2_TOLERANCE_M = 0.008


#: set by CI (`.ci/run`, which installs what these tests need): a test that would skip for a missing tool fails
NO_SKIPS_ENV = "PUSHLAB_NO_SKIPS"


def needs(reason: str | None) -> None:
    """Skip the test, saying why, when `reason` names something this machine lacks (Chromium, a PostgreSQL
    server); under CI (`PUSHLAB_NO_SKIPS=1`) fail instead, so a check that never ran never reads as passed."""
    if reason is None:
        return
    if os.environ.get(NO_SKIPS_ENV) == "1":
        pytest.fail(f"{reason} ({NO_SKIPS_ENV}=1: CI installs it, so its absence is a failure)")
    pytest.skip(reason)


def wait_for(predicate: Callable[[], object], timeout_s: float, what: str, period_s: float = 0.02) -> object:
    """Poll `predicate` until it returns something truthy (`services.runtime.bounded_wait`); fail the test naming
    `what` on timeout."""
    try:
        return wait_until(predicate, timeout_s, what, period_s=period_s)
    except TimeoutError as exc:
        pytest.fail(f"timed out waiting for {exc}")


def trainer_processes(pid: int) -> list:
    """A learner's online trainers (its process pool's spawned worker, there once a version is training)."""
    import psutil

    try:
        children = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    return [c for c in children if "multiprocessing" in " ".join(c.cmdline())]


def write_lab_config(
    directory: Path, services: str, *, lab_id: str = "test", port: int | None = None, launcher: str = ""
) -> Path:
    path = directory / "lab.toml"
    launcher_block = f"""[launcher]
heartbeat_timeout_s = 2.0
restart_backoff_initial_s = 0.1
stop_timeout_s = 5.0
status_period_s = 0.2
{launcher}
"""
    path.write_text(lab_file_text(directory, lab_id, launcher_block + services, hub_port=port))
    return path
