"""Fixtures shared by the suite (helpers that tests import are in `tests/helpers.py`)."""

from __future__ import annotations

from collections.abc import Iterator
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
    """A real push model for the planner's tests: N2 trained on the 400-push fixture (about 10 s), once for the
    whole run: parallel workers share the folder above their own temporary ones, the first trains under a lock
    and the others load what it saved (`train_fixture_model` returns an artifact already there)."""
    import fcntl
    import os

    from services.tools.plan_bench.fixture_model import train_fixture_model

    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "planner-model"  # this run's
    shared.mkdir(exist_ok=True)
    with (shared / ".lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        return train_fixture_model(shared)


#: files whose tests take longest (`--durations`, issue 22): collected first and, with xdist's reordering of
#: groups by their number of tests turned off (`--no-loadscope-reorder` in pyproject), started first, so the suite
#: does not end on one worker running a long file that began last
SLOW_FILES = (
    "integration/test_demo.py",
    "integration/test_benches.py",
    "integration/test_explorer.py",
    "integration/test_learner_commands.py",
    "integration/test_learner_search.py",
    "integration/test_cell_pushes.py",
    "integration/test_robot_resilience.py",
    "integration/test_planner_node.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """`integration` on every test under tests/integration, each file one xdist group (its tests run on one
    worker, in order: they share robot addresses and labs); `slow` on those of SLOW_FILES (`make unit` runs
    neither); the slow files first. Tests outside tests/integration go to whichever worker is free."""
    root = Path(__file__).parent

    def rank(item: pytest.Item) -> int:
        rel = Path(str(item.path)).relative_to(root).as_posix()
        return SLOW_FILES.index(rel) if rel in SLOW_FILES else len(SLOW_FILES)

    for item in items:
        rel = Path(str(item.path)).relative_to(root).as_posix()
        if rel.startswith("integration/"):
            item.add_marker(pytest.mark.integration)
            item.add_marker(pytest.mark.xdist_group(rel))  # a file's tests on one worker: its addresses, its labs
        if rel in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
    items.sort(key=rank)  # stable: the order within a file and among the rest stays


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """With PUSHLAB_TEST_CPU=FILE, each test's CPU seconds (this process and every child it reaped: the labs,
    services and commands it ran) are appended to FILE, a line `<seconds>\\t<test id>`: what to cut when the suite
    is CPU-bound, which `--durations` (wall time, shared with the tests beside it) cannot say."""
    import os
    import resource

    out = os.environ.get("PUSHLAB_TEST_CPU")
    if not out:
        yield
        return

    def used() -> float:
        me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime

    before = used()
    yield
    with open(out, "a") as f:
        f.write(f"{used() - before:.2f}\t{item.nodeid}\n")
