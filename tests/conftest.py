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


#: integration files whose tests share nothing (no module fixture; each test its own addresses, lab or command):
#: each of their tests is an xdist unit of its own, so their long tests spread over the workers
SPLIT_FILES = ("integration/test_benches.py", "integration/test_explorer.py", "integration/test_learner_commands.py")

#: the longest units (a file, or a test of SPLIT_FILES), longest first (`--durations`, issue 22); marked `slow`
LONG_UNITS = (
    "integration/test_benches.py::test_bench_plan_",
    "integration/test_explorer.py::test_kill_9_",
    "integration/test_demo.py",
    "integration/test_benches.py::test_bench_explore_",
    "integration/test_learner_search.py",
    "integration/test_learner_commands.py::test_report_models_",
    "integration/test_explorer.py::test_two_robots_",
    "integration/test_benches.py::test_bench_fuzz_",
    "integration/test_cell_pushes.py",
    "integration/test_benches.py::test_bench_soak_",
    "integration/test_robot_resilience.py",
    "integration/test_planner_node.py",
)

#: integration files that mostly wait on real time (watchdogs, restarts, timeouts: under half a core busy), most
#: waiting first. Each long unit starts beside one of them, so a worker that waits leaves its core to the long
#: unit on the other, and the suite does not end on two workers that both wait (`--no-loadscope-reorder` keeps it)
WAITING_FILES = (
    "integration/test_sim_rtde_watchdog.py",
    "integration/test_robot_watchdog.py",
    "integration/test_recorder.py",
    "integration/test_sim_rtde_fuzz.py",
    "integration/test_sim_ur_rtde.py",
    "integration/test_ur_rtde_conformance.py",
    "integration/test_isolated_arm.py",
    "integration/test_sim_ur5e.py",
    "integration/test_sim_bus.py",
    "integration/test_monitor.py",
    "integration/test_launcher.py",
    "integration/test_access_control.py",
    "integration/test_sim_ur_rtde_kinematics.py",
    "integration/test_learner_node.py",
    "integration/test_foxglove_bridge.py",
)


@pytest.hookimpl(wrapper=True)  # after pytest's own reordering by fixture scope, which would undo this order
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> Iterator[None]:
    """`integration` on every test under tests/integration, each integration file one xdist group (its tests on
    one worker, in order: they share robot addresses and labs) but the tests of SPLIT_FILES, each its own unit;
    `slow` on the LONG_UNITS (`make unit` runs neither). The order: long units and WAITING_FILES alternately,
    then the other integration files, then the rest (unit and sim tests: short, each its own unit)."""
    root = Path(__file__).parent

    def position(item: pytest.Item) -> int:
        rel = Path(str(item.path)).relative_to(root).as_posix()
        nodeid = f"{rel}::{item.name}"
        for i, unit in enumerate(LONG_UNITS):
            if nodeid.startswith(unit if "::" in unit else unit + "::"):
                return 2 * i
        if rel in WAITING_FILES:
            return 2 * WAITING_FILES.index(rel) + 1
        return 2 * (len(LONG_UNITS) + len(WAITING_FILES)) + (0 if rel.startswith("integration/") else 1)

    for item in items:  # before the yield: `-m` deselects by these markers
        rel = Path(str(item.path)).relative_to(root).as_posix()
        if rel.startswith("integration/"):
            item.add_marker(pytest.mark.integration)
            if rel not in SPLIT_FILES:
                item.add_marker(pytest.mark.xdist_group(rel))
            if position(item) % 2 == 0 and position(item) < 2 * len(LONG_UNITS):
                item.add_marker(pytest.mark.slow)
    yield
    items.sort(key=position)  # stable: the order within a file and among the rest stays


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
