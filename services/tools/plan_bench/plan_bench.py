"""`pushlab bench plan`: every strategy x executor on the scenarios of `[services.planner]` (or a scenarios file),
executed closed loop against the in-process cell (the sim's physics with its process noise on, the robot's
motions, tag localisation on rendered frames), in worker processes. Per run: reached or not by the sim's ground
truth (the executor stops on the camera's pose; the camera's verdict is kept beside), pushes, the final SE(2)
error of the true pose and of the measured one, collisions of any part (box, pusher, arm) with any obstacle or
the table, and the box leaving the table top, checked at every physics step; the time of every OMPL solve and
of every plan (all its attempts). Also open-loop execution of one plan (thesis figure 5.13) and MPC without
plan reuse, to measure what reuse does.

Each run starts from its own seed alone (the arm at home, the process and sensor noise, the planner's and
OMPL's generators seeded per run), so a run's numbers do not depend on which worker ran it or what ran before."""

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
from services.runtime.goal_line import Goal

STRATEGIES: tuple[PlanningStrategy, ...] = ("random", "directed", "steered", "chained")
CLOSED_LOOP: tuple[ExecutorName, ...] = ("mpc", "multi_step")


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
    with_obstacles: bool
    reached: bool  # by the sim's ground truth: the true pose within the goal threshold
    camera_reached: bool  # the executor's own verdict, by the camera's pose
    pushes: int
    true_error: float
    measured_error: float
    collisions: int  # of any part, every kind (`collisions_by_kind`)
    collisions_by_kind: dict[str, int]
    solve_times_s: list[float]
    plan_times_s: list[float]
    plans: int
    reused_plans: int
    failed_solves: int
    reason: str
    wall_s: float
    trajectory: list[list[float]] = field(default_factory=list)
    true_trajectory: list[list[float]] = field(default_factory=list)
    first_plan: list[list[float]] = field(default_factory=list)
    fallback_plans: int = 0  # at the planner's spread_fallback_confidence_ratio (results older than it: 0)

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
def seed_ompl(seed: int) -> None:
    """OMPL's generators from `seed`: every planner and sampler made after this draws from a sequence that
    depends on it alone. OMPL reseeds its seed generator on every call but says, after the first, that sampling
    already started; a run makes every OMPL object it uses after this call, so the warning does not apply."""
    from services.planner.ompl_bindings import ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(seed % (2**31 - 1) + 1)
    finally:
        ou.setLogLevel(level)


def run_chunk(config_path: str, artifact: str, scenario: PlanScenario, runs: list[BenchRun]) -> list[RunResult]:
    """Runs of one scenario in this process: one in-process cell with the scenario's obstacles, each run from
    its own seed."""
    import time

    from lab_config import load_lab_config
    from protocols.messages import SE2Pose
    from protocols.se2 import se2_distance
    from services.planner.plan_execution import PlanExecutor
    from services.planner.planner_model import push_model
    from services.planner.planning_cell import PlanningCell
    from services.planner.push_planner import PushPlanner
    from services.tools.in_process_cell import in_process_cell
    from services.tools.plan_bench.sim_link import InProcessLink

    lab = load_lab_config(config_path)
    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    model = push_model(lab, Path(artifact))
    cell_cfg = lab.cell.model_copy(update={"obstacles": scenario.obstacles})
    goal = SE2Pose.of(*scenario.goal)
    out = []
    with in_process_cell(lab, cell_cfg) as cell:
        planning_cell = PlanningCell.for_lab(lab, cfg, cell_cfg)
        for run in runs:
            t0 = time.perf_counter()
            seed_ompl(run.rng_seed)
            cell.start_run(SE2Pose.of(*scenario.start), run.rng_seed)
            link = InProcessLink(cell)
            planner = PushPlanner(model, planning_cell, cfg, seed=run.rng_seed)
            record = PlanExecutor(planner, link, cfg).run(
                run.executor, scenario.goal, strategy=run.strategy, reuse_plans=run.reuse
            )
            true_error = se2_distance(cell.true_pose(), goal, cfg.rotation_weight_m_per_rad)
            out.append(
                RunResult(
                    run=run,
                    kind=scenario.kind,
                    with_obstacles=scenario.has_obstacles,
                    reached=true_error <= cfg.goal_threshold_m,
                    camera_reached=record.reached,
                    pushes=record.pushes_count,
                    true_error=true_error,
                    measured_error=record.final_distance(cfg.rotation_weight_m_per_rad),
                    collisions=cell.collisions.total,
                    collisions_by_kind=dict(cell.collisions.counts),
                    solve_times_s=record.solve_times_s,
                    plan_times_s=record.plan_times_s,
                    plans=len(record.plans),
                    reused_plans=record.reused_plans_count,
                    failed_solves=record.failed_solves_count,
                    reason=record.reason,
                    wall_s=time.perf_counter() - t0,
                    trajectory=[p.tolist() for p in record.trajectory],
                    true_trajectory=[list(p.as_tuple()) for p in link.truth],
                    first_plan=record.plans[0].poses.tolist() if record.plans else [],
                    fallback_plans=record.fallback_plans_count,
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
    scenarios: tuple[PlanScenario, ...],
    runs: list[BenchRun],
    workers: int,
    on_done: Callable[[list[RunResult]], None] = lambda r: None,
    per_chunk: int = 4,
) -> list[RunResult]:
    by_name = {s.name: s for s in scenarios}
    results: list[RunResult] = []
    parts = chunks(runs, per_chunk)
    if workers <= 1:
        for name, rs in parts:
            done = run_chunk(config_path, str(artifact), by_name[name], rs)
            results += done
            on_done(done)
        return results
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_chunk, config_path, str(artifact), by_name[name], rs) for name, rs in parts]
        try:
            for f in as_completed(futures):
                done = f.result()
                results += done
                on_done(done)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)  # say what broke now, not after every other chunk
            raise
    return sorted(results, key=lambda r: runs.index(r.run))


# --- figures of merit -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    label: str
    runs: int
    success: float  # by the true pose
    camera_success: float  # by the camera's pose (the executor's verdict)
    pushes_median: float
    true_error_median_m: float
    collisions: int
    solves: int
    reused: int
    solve_median_s: float
    solve_p95_s: float
    plans: int  # plans solved for (each may take several solves)
    plan_median_s: float
    plan_p95_s: float


def _stat(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else 0.0


def row_of(label: str, results: list[RunResult]) -> Row:
    times = [t for r in results for t in r.solve_times_s]
    plan_times = [t for r in results for t in r.plan_times_s]
    return Row(
        label=label,
        runs=len(results),
        success=float(np.mean([r.reached for r in results])) if results else 0.0,
        camera_success=float(np.mean([r.camera_reached for r in results])) if results else 0.0,
        pushes_median=_stat([r.pushes for r in results], 50),
        true_error_median_m=_stat([r.true_error for r in results], 50),
        collisions=sum(r.collisions for r in results),
        solves=len(times),
        reused=sum(r.reused_plans for r in results),
        solve_median_s=_stat(times, 50),
        solve_p95_s=_stat(times, 95),
        plans=len(plan_times),
        plan_median_s=_stat(plan_times, 50),
        plan_p95_s=_stat(plan_times, 95),
    )


def obstacle_runs(results: list[RunResult]) -> list[RunResult]:
    return [r for r in results if r.with_obstacles]


def combination_rows(results: list[RunResult], obstacles_only: bool = False) -> list[Row]:
    """One row per executor x strategy (reuse on), then open loop and no-reuse."""
    chosen = obstacle_runs(results) if obstacles_only else results
    rows = []
    keys = sorted({(r.run.executor, r.run.strategy, r.run.reuse) for r in chosen}, key=lambda k: (not k[2], k[0], k[1]))
    for ex, st, reuse in keys:
        group = [r for r in chosen if (r.run.executor, r.run.strategy, r.run.reuse) == (ex, st, reuse)]
        rows.append(row_of(f"{ex} / {st}" + ("" if reuse else " / no reuse"), group))
    return rows


def collision_kinds(results: list[RunResult]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in results:
        for kind, n in r.collisions_by_kind.items():
            out[kind] = out.get(kind, 0) + n
    return out


def judge(results: list[RunResult], goal: Goal) -> str:
    """The goal's conditions over the obstacle scenarios; returns the detail the goal line carries (the camera's
    verdict beside the truth's, collisions by kind, time per solve beside time per plan)."""
    obstacles = obstacle_runs(results)
    winner = [r for r in obstacles if (r.run.executor, r.run.strategy, r.run.reuse) == ("multi_step", "chained", True)]
    row = row_of("goal", winner)
    times = row_of("all", obstacles)
    truly = sum(r.reached for r in winner)
    scenarios = len({r.run.scenario for r in winner})
    goal.judge(
        "success_ratio",
        row.success if winner else None,
        f"multi-step MPC + chained {truly}/{len(winner)} = {100 * row.success:.1f} % by the true pose over "
        f"{scenarios} obstacle scenarios",
    )
    kinds = collision_kinds(winner)
    listed = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())) or "none"
    goal.judge("collisions", row.collisions if winner else None, f"{row.collisions} collision(s) ({listed})")
    goal.judge(
        "plan_median_s",
        times.plan_median_s if times.plans else None,
        f"per plan median {times.plan_median_s:.2f} s",
    )
    goal.judge(
        "plan_p95_s",
        times.plan_p95_s if times.plans else None,
        f"p95 {times.plan_p95_s:.2f} s over {times.plans} plans",
    )
    camera = sum(r.camera_reached for r in winner)
    return (
        f"the camera's verdict: {camera}/{len(winner)} reached; per OMPL solve: median {times.solve_median_s:.2f} s, "
        f"p95 {times.solve_p95_s:.2f} s over {times.solves} solves"
    )
