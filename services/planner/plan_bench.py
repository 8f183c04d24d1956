"""`pushlab bench plan`: every strategy x executor on the scenarios of `[services.planner]` (translations,
rotations, around an obstacle, through a gap), executed closed loop against the in-process cell (the sim's
physics with its process noise on, the robot's motions, tag localisation on rendered frames), in worker
processes. Per run: reached or not, pushes, the final SE(2) error (true pose, and as the camera measured it),
box-obstacle collisions (the sim's contacts), the time of every OMPL solve. Also open-loop execution of one
plan (thesis figure 5.13) and MPC without plan reuse, to measure what reuse does."""

from __future__ import annotations

import multiprocessing
import zlib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocols.messages.plan import ExecutorName, PlanningStrategy
from services.planner.config import PlannerConfig, PlanScenario

STRATEGIES: tuple[PlanningStrategy, ...] = ("random", "directed", "steered", "chained")
CLOSED_LOOP: tuple[ExecutorName, ...] = ("mpc", "multi_step")
GOAL_SUCCESS_RATIO = 0.97
GOAL_MEDIAN_S, GOAL_P95_S = 1.0, 5.0


@dataclass(frozen=True)
class BenchRun:
    scenario: str
    strategy: PlanningStrategy
    executor: ExecutorName
    seed: int
    reuse: bool = True
    #: matrix: strategy x executor; goal: extra seeds of multi-step + chained; open_loop; no_reuse
    group: str = "matrix"

    @property
    def rng_seed(self) -> int:
        return zlib.crc32(f"{self.scenario}/{self.strategy}/{self.executor}/{self.seed}/{self.reuse}".encode())


@dataclass
class RunResult:
    run: BenchRun
    kind: str
    reached: bool
    pushes: int
    true_error: float
    measured_error: float
    collisions: int
    solve_times_s: list[float]
    plans: int
    reused_plans: int
    failed_solves: int
    reason: str
    wall_s: float
    trajectory: list[list[float]] = field(default_factory=list)
    true_trajectory: list[list[float]] = field(default_factory=list)
    first_plan: list[list[float]] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> RunResult:
        return cls(**{**raw, "run": BenchRun(**raw["run"])})


@dataclass(frozen=True)
class BenchSize:
    seeds: int  # per scenario for every strategy x executor, open loop and no-reuse
    goal_seeds: int  # per obstacle scenario for multi-step + chained


SIZES = {"default": BenchSize(seeds=1, goal_seeds=20), "full": BenchSize(seeds=5, goal_seeds=50)}


def bench_runs(scenarios: tuple[PlanScenario, ...], size: BenchSize) -> list[BenchRun]:
    runs: list[BenchRun] = []
    for sc in scenarios:
        for seed in range(size.seeds):
            runs.append(BenchRun(sc.name, "directed", "greedy", seed))  # algorithm 3.4 samples directed pushes
            runs += [BenchRun(sc.name, st, ex, seed) for st in STRATEGIES for ex in CLOSED_LOOP]
            runs.append(BenchRun(sc.name, "chained", "open_loop", seed, group="open_loop"))
            runs += [BenchRun(sc.name, "chained", ex, seed, reuse=False, group="no_reuse") for ex in CLOSED_LOOP]
        if sc.has_obstacles:
            runs += [
                BenchRun(sc.name, "chained", "multi_step", seed, group="goal")
                for seed in range(size.seeds, size.goal_seeds)
            ]
    return runs


# --- in a worker process --------------------------------------------------------------------------------------
_ompl_seeded = False


def run_chunk(config_path: str, artifact: str, scenario_name: str, runs: list[BenchRun]) -> list[RunResult]:
    """Runs of one scenario in this process: one in-process cell with the scenario's obstacles."""
    import time

    from lab_config import load_lab_config
    from protocols.messages import SE2Pose
    from protocols.se2 import se2_distance
    from services.in_process_cell import in_process_cell
    from services.planner.ompl_bindings import ou
    from services.planner.plan_execution import PlanExecutor
    from services.planner.planner_model import push_model
    from services.planner.planning_cell import PlanningCell
    from services.planner.push_planner import PushPlanner
    from services.planner.sim_link import InProcessLink

    lab = load_lab_config(config_path)
    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    scenario = next(s for s in cfg.scenarios if s.name == scenario_name)
    global _ompl_seeded
    if not _ompl_seeded:  # OMPL's own state sampler: seeded once per process, before any sampler exists (facts)
        ou.RNG.setSeed(runs[0].rng_seed % (2**31) or 1)
        _ompl_seeded = True
    model = push_model(lab, Path(artifact))
    cell_cfg = lab.cell.model_copy(update={"obstacles": scenario.obstacles})
    goal = SE2Pose.of(*scenario.goal)
    out = []
    with in_process_cell(lab, cell_cfg) as cell:
        planning_cell = PlanningCell.for_lab(lab, cfg, cell_cfg)
        for run in runs:
            t0 = time.perf_counter()
            cell.reset_box(SE2Pose.of(*scenario.start))
            cell.box_obstacle_contacts = 0
            link = InProcessLink(cell)
            planner = PushPlanner(model, planning_cell, cfg, seed=run.rng_seed)
            record = PlanExecutor(planner, link, cfg).run(
                run.executor, scenario.goal, strategy=run.strategy, reuse_plans=run.reuse
            )
            truth = link.truth[-1] if link.truth else cell.true_pose()
            out.append(
                RunResult(
                    run=run,
                    kind=scenario.kind,
                    reached=record.reached,
                    pushes=record.pushes_count,
                    true_error=se2_distance(truth, goal, cfg.rotation_weight_m_per_rad),
                    measured_error=record.final_distance(cfg.rotation_weight_m_per_rad),
                    collisions=cell.box_obstacle_contacts,
                    solve_times_s=record.solve_times_s,
                    plans=len(record.plans),
                    reused_plans=record.reused_plans_count,
                    failed_solves=record.failed_solves_count,
                    reason=record.reason,
                    wall_s=time.perf_counter() - t0,
                    trajectory=[p.tolist() for p in record.trajectory],
                    true_trajectory=[list(p.as_tuple()) for p in link.truth],
                    first_plan=record.plans[0].poses.tolist() if record.plans else [],
                )
            )
    return out


def chunks(runs: list[BenchRun], per_chunk: int) -> list[tuple[str, list[BenchRun]]]:
    by: dict[str, list[BenchRun]] = {}
    for r in runs:
        by.setdefault(r.scenario, []).append(r)
    out = []
    for name, rs in by.items():
        out += [(name, rs[i : i + per_chunk]) for i in range(0, len(rs), per_chunk)]
    return sorted(out, key=lambda c: -len(c[1]))


def run_bench(
    config_path: str,
    artifact: Path,
    runs: list[BenchRun],
    workers: int,
    on_done: Callable[[list[RunResult]], None] = lambda r: None,
    per_chunk: int = 4,
) -> list[RunResult]:
    results: list[RunResult] = []
    parts = chunks(runs, per_chunk)
    if workers <= 1:
        for name, rs in parts:
            done = run_chunk(config_path, str(artifact), name, rs)
            results += done
            on_done(done)
        return results
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_chunk, config_path, str(artifact), name, rs) for name, rs in parts]
        for f in as_completed(futures):
            done = f.result()
            results += done
            on_done(done)
    return results


# --- figures of merit -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    label: str
    runs: int
    success: float
    pushes_median: float
    true_error_median_m: float
    collisions: int
    solves: int
    reused: int
    solve_median_s: float
    solve_p95_s: float


def row_of(label: str, results: list[RunResult]) -> Row:
    times = [t for r in results for t in r.solve_times_s]
    return Row(
        label=label,
        runs=len(results),
        success=float(np.mean([r.reached for r in results])) if results else 0.0,
        pushes_median=float(np.median([r.pushes for r in results])) if results else 0.0,
        true_error_median_m=float(np.median([r.true_error for r in results])) if results else 0.0,
        collisions=sum(r.collisions for r in results),
        solves=len(times),
        reused=sum(r.reused_plans for r in results),
        solve_median_s=float(np.median(times)) if times else 0.0,
        solve_p95_s=float(np.percentile(times, 95)) if times else 0.0,
    )


def obstacle_runs(results: list[RunResult]) -> list[RunResult]:
    return [r for r in results if r.kind in ("obstacle", "gap")]


def combination_rows(results: list[RunResult], kinds: tuple[str, ...] | None = None) -> list[Row]:
    """One row per executor x strategy (reuse on), then open loop and no-reuse (over the given scenario kinds)."""
    chosen = [r for r in results if kinds is None or r.kind in kinds]
    rows = []
    keys = sorted({(r.run.executor, r.run.strategy, r.run.reuse) for r in chosen}, key=lambda k: (not k[2], k[0], k[1]))
    for ex, st, reuse in keys:
        group = [r for r in chosen if (r.run.executor, r.run.strategy, r.run.reuse) == (ex, st, reuse)]
        rows.append(row_of(f"{ex} / {st}" + ("" if reuse else " / no reuse"), group))
    return rows


def goal_verdict(results: list[RunResult], threshold: float) -> tuple[bool, str]:
    """Success as the lab judges it (the camera's pose within the goal threshold); the truth is reported."""
    obstacles = obstacle_runs(results)
    winner = [r for r in obstacles if (r.run.executor, r.run.strategy, r.run.reuse) == ("multi_step", "chained", True)]
    row = row_of("goal", winner)
    times = row_of("all", obstacles)
    met = (
        bool(winner)
        and row.success >= GOAL_SUCCESS_RATIO
        and row.collisions == 0
        and times.solves > 0
        and times.solve_median_s <= GOAL_MEDIAN_S
        and times.solve_p95_s <= GOAL_P95_S
    )
    truly = sum(r.reached and r.true_error <= threshold for r in winner)
    detail = (
        f"multi-step MPC + chained {sum(r.reached for r in winner)}/{len(winner)} = {100 * row.success:.1f} % "
        f"with {row.collisions} collision(s), the true pose within {threshold:g} in {truly}; planning on obstacle "
        f"scenarios: median {times.solve_median_s:.2f} s, p95 {times.solve_p95_s:.2f} s over {times.solves} solves"
    )
    return met, detail


GOAL_TEXT = (
    "goal (multi-step MPC + chained >= 97 % success with zero collisions on obstacle scenarios; "
    "planning time per plan on obstacle scenarios median <= 1 s and p95 <= 5 s)"
)
