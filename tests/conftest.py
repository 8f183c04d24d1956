"""Fixtures shared by the suite (helpers that tests import are in `tests/helpers.py`)."""

from __future__ import annotations

from pathlib import Path

import pytest

# OMPL 1.7.0 loads a second libompl unless its loader is replaced first, and then crashes at interpreter exit,
# which would turn pytest's exit status into 139 whatever the tests did: the planner's import does the fix,
# before any test module can import ompl itself (shared/reference/ompl-control-python-facts.md)
import services.planner.ompl_bindings  # noqa: F401


@pytest.fixture
def lab_dir(tmp_path: Path) -> Path:
    return tmp_path


@pytest.fixture(scope="session")
def planner_artifact(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real push model for the planner's tests: N2 trained on the 400-push fixture (about 10 s, once)."""
    from services.planner.planner_model import train_fixture_model

    return train_fixture_model(tmp_path_factory.mktemp("planner-model"))
