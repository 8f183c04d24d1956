"""`pushlab bench explore`: pushes per wall-clock hour of the full exploration pipeline (launcher, recorder, sim,
robot through ur_rtde, camera, explorer; snapshots, localisation, MCAP recording) for one robot and for a farm,
next to the in-process floor measured in the same run (`in_process_floor.py`); with `--online-pushes`, one robot's
rate with the learner training online against the same exploration without it (`online_rate.py`)."""

from __future__ import annotations

import multiprocessing
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import Queue
from pathlib import Path

from rich.console import Console

from lab_config import DEFAULT_CONFIG, LabConfig, load_lab_config
from services.runtime.goal_line import Goal
from services.tools.exploration.exploration_run import ExploreOutcome, plan_robot_labs, run_exploration
from services.tools.exploration.in_process_floor import FloorResult, run_floor
from services.tools.exploration.online_rate import OnlineRate, learning_lab, logged_versions, without_learner_lab


@dataclass
class ExploreBench:
    floor: FloorResult
    one: ExploreOutcome
    farm: ExploreOutcome | None
    robots: int
    recorded_bytes: int
    online: OnlineRate | None = None

    @property
    def floor_ratio(self) -> float:
        return self.floor.pushes_per_hour / self.one.pushes_per_hour if self.one.pushes_per_hour else float("inf")

    @property
    def farm_speedup(self) -> float:
        if self.farm is None or not self.one.pushes_per_hour:
            return 0.0
        return self.farm.pushes_per_hour / self.one.pushes_per_hour

    @property
    def judged(self) -> tuple[str, ...]:
        """The limits this run judges: the farm's and the online run's only where they ran."""
        return (
            ("pushes_per_hour", "floor_ratio")
            + (("farm_speedup",) if self.farm is not None else ())
            + (("online_rate_ratio",) if self.online is not None else ())
        )

    def judge(self, goal: Goal) -> None:
        """The limits of `judged` (`pushlab bench explore`)."""
        goal.judge("pushes_per_hour", self.one.pushes_per_hour, f"one robot {self.one.pushes_per_hour:,.0f}/h")
        goal.judge("floor_ratio", self.floor_ratio, f"{self.floor_ratio:.2f}x the floor")
        if self.farm is not None:
            goal.judge("farm_speedup", self.farm_speedup, f"farm of {self.robots} {self.farm_speedup:.2f}x one robot")
        if self.online is not None:
            o = self.online
            shown = f"training online {o.ratio:.2f}x the push rate without ({len(o.versions)} versions)"
            goal.judge("online_rate_ratio", o.ratio if o.versions else None, shown)


def _online_rate(lab: LabConfig, work: Path, pushes: int, console: Console, runs: Path) -> OnlineRate:
    """The same exploration (seed, pushes) without a learner, then with the learner training online on it."""
    without = _pipeline(without_learner_lab(lab, work / "without-labs"), work, "without", pushes, 1, console, runs)
    learning = _pipeline(learning_lab(lab, work / "learning-labs"), work, "learning", pushes, 1, console, runs)
    return OnlineRate(without, learning, logged_versions(learning))


def _pipeline(
    lab: LabConfig, work: Path, name: str, pushes: int, robots: int, console: Console, runs: Path
) -> ExploreOutcome:
    dataset = work / name
    labs, _ = plan_robot_labs(lab, dataset, pushes, robots, work / f"{name}-labs", real_time_factor=0.0, runs_dir=runs)
    outcome = run_exploration(labs, dataset, pushes, console, timeout_s=pushes * 5.0 + 120.0)
    if outcome.samples < pushes:
        raise RuntimeError(f"{name}: only {outcome.samples}/{pushes} samples (sessions: {outcome.sessions})")
    return outcome


def _floor_child(config: str, dataset: str, pushes: int, results: Queue) -> None:
    results.put(run_floor(load_lab_config(config), Path(dataset), pushes))


def _floor_in_child(config: Path, dataset: Path, pushes: int) -> FloorResult:
    """The floor runs in a fresh process: the renderer (EGL, llvmpipe threads) it leaves behind slowed the
    pipeline measured after it in the same process by a fifth."""
    ctx = multiprocessing.get_context("spawn")
    results = ctx.Queue()
    child = ctx.Process(target=_floor_child, args=(str(config), str(dataset), pushes, results), daemon=True)
    child.start()
    try:
        result = results.get(timeout=pushes * 10.0 + 120.0)
    finally:
        child.join(timeout=30)
        if child.is_alive():
            child.kill()
    assert isinstance(result, FloorResult)
    return result


def run_explore_bench(
    pushes: int,
    farm_pushes: int,
    floor_pushes: int,
    robots: int,
    console: Console,
    progress: Callable[[str], None] = print,
    config: Path = DEFAULT_CONFIG,
    online_pushes: int = 0,
) -> ExploreBench:
    """`online_pushes` > 0: also the push rate with online training against without (`online_rate.py`)."""
    lab = load_lab_config(config)
    with tempfile.TemporaryDirectory(prefix="pushlab-explore-bench-") as tmp:
        work = Path(tmp)
        runs = work / "runs"
        progress(f"in-process floor: {floor_pushes} pushes (in a process of its own)")
        floor = _floor_in_child(config, work / "floor", floor_pushes)
        progress(f"full pipeline, one robot: {pushes} pushes")
        one = _pipeline(lab, work, "one", pushes, 1, console, runs)
        farm = None
        if robots > 1:
            progress(f"full pipeline, a farm of {robots}: {farm_pushes} pushes")
            farm = _pipeline(lab, work, "farm", farm_pushes, robots, console, runs)
        online = None
        if online_pushes:
            progress(f"one robot without a learner, then with it training online: {online_pushes} pushes each")
            online = _online_rate(lab, work, online_pushes, console, runs)
        recorded = sum(p.stat().st_size for p in runs.rglob("*.mcap"))
    return ExploreBench(floor, one, farm, robots, recorded, online)
