"""Shared test helpers: lab_config files in tmp, bounded waits (free ports and process starts:
`services.service_processes`)."""

from __future__ import annotations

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

__all__ = ["PYTHON", "REPO", "free_port", "stop_process", "wait_for", "write_lab_config"]

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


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
