"""Shared test helpers: lab_config files in tmp, bounded waits (free ports and process starts:
`services.service_processes`)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

# OMPL 1.7.0 loads a second libompl unless its loader is replaced first, and then crashes at interpreter exit,
# which would turn pytest's exit status into 139 whatever the tests did: the planner's import does the fix,
# before any test module can import ompl itself (shared/reference/ompl-control-python-facts.md)
import services.planner.ompl_bindings  # noqa: F401
from services.service_processes import free_port, lab_file_text, stop_process

__all__ = ["CAMERA_SE2_TOLERANCE_M", "PYTHON", "REPO", "free_port", "stop_process", "wait_for", "write_lab_config"]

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
    """Poll `predicate` until it returns something truthy; fail the test naming `what` on timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(period_s)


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


@pytest.fixture
def lab_dir(tmp_path: Path) -> Path:
    return tmp_path


@pytest.fixture(scope="session")
def planner_artifact(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real push model for the planner's tests: N2 trained on the 400-push fixture (about 10 s, once)."""
    from services.planner.planner_model import train_fixture_model

    return train_fixture_model(tmp_path_factory.mktemp("planner-model"))
