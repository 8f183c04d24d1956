"""`pushlab bench active`, second part: planning with the learnt model's spread. The obstacle scenarios of
`[services.planner]` executed closed loop (multi-step MPC, chained strategy: the thesis's best) against the
in-process cell by `pushlab bench plan`'s runner (the sim's process noise, tag localisation on rendered frames,
every collision of any part at every physics step), once with the clearance fixed and once spread-aware
(`services/planner/spread_margins.py`), both at one base clearance small enough that the fixed one touches
obstacles. Same seeds on both sides; the model is the version announced last in the first part's first
uncertainty run (an ensemble: its spread is its members' disagreement plus the noise none of them can know)."""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import tomli_w

from lab_config import load_lab_config
from protocols import model_artifact as ma
from services.planner.config import PlannerConfig
from services.runtime.goal_line import Goal
from services.tools.plan_bench.bench_output import write_results
from services.tools.plan_bench.plan_bench import BenchRun, RunResult, run_bench

#: the box's contacts that count as hitting an obstacle (services/sim/collision_watch.py)
BOX_OBSTACLE = "box-obstacle"


@dataclass(frozen=True)
class PlanningSide:
    name: str  # "fixed" or "spread-aware"
    runs: list[RunResult]

    @property
    def reached(self) -> int:
        return sum(r.reached for r in self.runs)

    @property
    def success(self) -> float:
        return self.reached / len(self.runs) if self.runs else 0.0

    @property
    def box_contacts(self) -> int:
        return sum(r.collisions_by_kind.get(BOX_OBSTACLE, 0) for r in self.runs)

    @property
    def collisions(self) -> int:
        return sum(r.collisions for r in self.runs)


def announced_model(models_dir: Path) -> Path:
    """The online version announced last in `models_dir`: the kept one trained on the most pushes."""
    best: tuple[float, Path] | None = None
    for manifest in sorted(models_dir.glob(f"*/{ma.MANIFEST_FILE}")):
        pushes = ma.load_artifact(manifest.parent).manifest.metrics.get("online_pushes")
        if pushes is not None and (best is None or pushes > best[0]):
            best = (pushes, manifest.parent)
    if best is None:
        raise FileNotFoundError(f"{models_dir}: no online model version")
    return best[1]


def planning_lab(config: str, out: Path, name: str, clearance_m: float, spread_aware: bool) -> Path:
    """The lab file with the planner's base clearance and chance constraint set; written into `out`."""
    raw = tomllib.loads(Path(load_lab_config(config).source).read_text())
    lab = copy.deepcopy(raw)
    planner = lab.setdefault("services", {}).setdefault("planner", {})
    planner.update(clearance_m=clearance_m, spread_aware=spread_aware)
    path = out / f"plan-{name}.toml"
    path.write_text(tomli_w.dumps(lab))
    load_lab_config(path)  # a bad derivation fails here, not in a worker
    return path


def run_planning_part(
    config: str,
    out: Path,
    artifact: Path,
    clearance_m: float,
    seeds: int,
    workers: int,
    on_done: Callable[[str, int, int], None] = lambda side, done, total: None,
) -> tuple[PlanningSide, PlanningSide]:
    """Both sides' runs; `on_done(side, executions done, of)` as they finish."""
    cfg = load_lab_config(config).services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    scenarios = tuple(s for s in cfg.scenarios if s.has_obstacles)
    if not scenarios:
        raise ValueError(f"{config}: [services.planner] has no scenario with obstacles")
    runs = [BenchRun(s.name, "chained", "multi_step", seed, group="spread") for s in scenarios for seed in range(seeds)]
    out.mkdir(parents=True, exist_ok=True)
    sides = []
    for name, aware in (("fixed", False), ("spread-aware", True)):
        lab = planning_lab(config, out, name, clearance_m, aware)
        finished: list[RunResult] = []

        def done(batch: list[RunResult], side: str = name, finished: list[RunResult] = finished) -> None:
            finished.extend(batch)
            on_done(side, len(finished), len(runs))

        on_done(name, 0, len(runs))
        side = PlanningSide(name, run_bench(str(lab), artifact, scenarios, runs, workers, done, per_chunk=2))
        meta = {"model": str(artifact), "seeds": seeds, "clearance_m": clearance_m, "spread_aware": aware,
                "scenarios": [s.name for s in scenarios]}  # fmt: skip
        write_results(out / name, side.runs, meta)  # `pushlab report plans --runs` draws them
        sides.append(side)
    return sides[0], sides[1]


def judge_planning(fixed: PlanningSide, aware: PlanningSide, clearance_m: float, goal: Goal) -> str:
    """The planning part's conditions: the fixed clearance touches obstacles (else the comparison says
    nothing), the spread-aware one does not, and it reaches the goal no less often."""
    goal.require(
        "the fixed clearance touches obstacles (the comparison's premise)",
        fixed.box_contacts > 0,
        f"fixed {clearance_m * 1000:g} mm: {fixed.box_contacts} box-obstacle contacts",
    )
    goal.judge("spread_contacts", aware.box_contacts, f"spread-aware: {aware.box_contacts} box-obstacle contacts")
    drop = fixed.success - aware.success
    goal.judge("success_drop", drop, f"success {aware.reached}/{len(aware.runs)} vs fixed {fixed.reached}/"
               f"{len(fixed.runs)}")  # fmt: skip
    return f"planning at {clearance_m * 1000:g} mm base clearance"
