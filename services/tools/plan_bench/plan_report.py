"""`pushlab report plans`: the planning trees of each strategy on one scenario (thesis figures 5.9-5.12),
executed vs planned box paths over the table with its obstacles (multi-step MPC and open loop, as in thesis
figure 5.13), final errors open vs closed loop, the effect of plan reuse, and planning times, as PNGs. Trees
are planned here with the model (no sim); executions come from a `pushlab bench plan` results file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon, Rectangle

from lab_config import LabConfig
from services.planner.config import PlannerConfig, PlanScenario
from services.planner.planning_cell import PlanningCell
from services.tools.plan_bench.plan_bench import STRATEGIES, RunResult, row_of


def _group(results: list[RunResult], executor: str, strategy: str, reuse: bool) -> list[RunResult]:
    """Runs of one executor x strategy x reuse, without the goal's extra seeds (every group: the same seeds)."""
    return [
        r for r in results
        if (r.run.executor, r.run.strategy, r.run.reuse) == (executor, strategy, reuse) and r.run.group != "goal"
    ]  # fmt: skip


COLOURS = {"random": "tab:gray", "directed": "tab:blue", "steered": "tab:orange", "chained": "tab:green"}


def _table(ax: Axes, cell: PlanningCell) -> None:
    hx, hy = cell.table_half_m
    ax.add_patch(Rectangle((-hx, -hy), 2 * hx, 2 * hy, fill=False, lw=1.5, color="k"))
    for o in cell.obstacles:
        ax.add_patch(Polygon(o.vertices, closed=True, color="tab:red", alpha=0.6))
    ax.set_xlim(-hx - 0.02, hx + 0.02)
    ax.set_ylim(-hy - 0.02, hy + 0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, table frame)")
    ax.set_ylabel("y (m)")


def _box(ax: Axes, cell: PlanningCell, pose: np.ndarray | list[float] | tuple[float, ...], **style: Any) -> None:
    corners = cell.corners(np.asarray(pose, dtype=float)[None])[0]
    ax.add_patch(Polygon(corners, closed=True, fill=False, **style))


def tree_figure(lab: LabConfig, cfg: PlannerConfig, scenario: PlanScenario, artifact: Path, out: Path) -> Path:
    from services.planner.planner_model import push_model
    from services.planner.push_planner import PushPlanner

    model = push_model(lab, artifact)
    cell = PlanningCell.for_lab(lab, cfg, lab.cell.model_copy(update={"obstacles": scenario.obstacles}))
    fig, axes = plt.subplots(2, 2, figsize=(12, 10))
    for ax, strategy in zip(axes.flat, STRATEGIES, strict=True):
        path = PushPlanner(model, cell, cfg, seed=1).plan(scenario.start, scenario.goal, strategy)
        _table(ax, cell)
        if path.tree is not None:
            poses = np.array(path.tree.poses).reshape(-1, 3)
            for child, parent in enumerate(path.tree.parents):
                if parent >= 0:
                    ax.plot(
                        *zip(poses[parent, :2], poses[child, :2], strict=True),
                        color=COLOURS[strategy],
                        lw=0.5,
                        alpha=0.5,
                    )
            ax.plot(poses[:, 0], poses[:, 1], ".", ms=2, color=COLOURS[strategy])
        ax.plot(path.poses[:, 0], path.poses[:, 1], "-", color="k", lw=2, label=f"plan: {path.pushes_count} pushes")
        _box(ax, cell, scenario.start, color="tab:blue", lw=1.5)
        _box(ax, cell, scenario.goal, color="tab:green", lw=1.5, ls="--")
        n = len(path.tree.poses) if path.tree else 0
        ax.set_title(
            f"{strategy}: {n} tree nodes, {path.planning_time_s:.2f} s, {'exact' if path.exact else 'approximate'}"
        )
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"planning trees on '{scenario.name}' (thesis figures 5.9-5.12), model {model.predictor.model_id}")
    fig.tight_layout()
    target = out / f"trees_{scenario.name}.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target


def trajectories_figure(
    lab: LabConfig, cfg: PlannerConfig, scenarios_run: tuple[PlanScenario, ...], results: list[RunResult], out: Path
) -> Path | None:
    """Per obstacle scenario: the first plan and where the box really went, multi-step MPC vs open loop."""
    ran = {r.run.scenario for r in results}
    scenarios = [s for s in scenarios_run if s.has_obstacles and s.name in ran]
    executors = ("multi_step", "open_loop")
    picks = {
        (row, col): next((r for r in _group(results, ex, "chained", True) if r.run.scenario == sc.name), None)
        for row, sc in enumerate(scenarios)
        for col, ex in enumerate(executors)
    }
    if not any(picks.values()):
        return None
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(11, 4.2 * len(scenarios)), squeeze=False)
    for (row, col), run in picks.items():
        ax, sc = axes[row, col], scenarios[row]
        if run is None:
            ax.set_axis_off()
            continue
        cell = PlanningCell.for_lab(lab, cfg, lab.cell.model_copy(update={"obstacles": sc.obstacles}))
        _table(ax, cell)
        plan = np.array(run.first_plan).reshape(-1, 3)
        truth = np.array(run.true_trajectory).reshape(-1, 3)
        if len(plan):
            ax.plot(plan[:, 0], plan[:, 1], "--", color="tab:purple", lw=1.5, label="first plan (predicted)")
        if len(truth):
            ax.plot(truth[:, 0], truth[:, 1], "-", color="k", lw=1.5, label="executed (true pose)")
            for pose in truth[:: max(1, len(truth) // 8)]:
                _box(ax, cell, pose, color="gray", lw=0.6)
            _box(ax, cell, truth[-1], color="k", lw=1.5)
        _box(ax, cell, sc.goal, color="tab:green", lw=1.5, ls="--")
        verdict = "reached" if run.reached else "not reached"
        ax.set_title(
            f"{sc.name}: {run.run.executor}, {verdict}, {run.pushes} pushes, "
            f"final error {1000 * run.true_error:.0f} mm, {run.collisions} collision(s)",
            fontsize=9,
        )
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("executed vs planned (thesis figure 5.13): closed loop (multi-step MPC) vs open loop, chained")
    fig.tight_layout()
    target = out / "executed_vs_planned.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target


def comparison_figure(results: list[RunResult], out: Path) -> Path:
    """Success, pushes and final error per executor x strategy; reuse on vs off; solve times per strategy."""
    fig, axes = plt.subplots(1, 3, figsize=(17, 5))
    labels, success, errors = [], [], []
    for ex in ("greedy", "mpc", "multi_step", "open_loop"):
        for st in STRATEGIES:
            group = _group(results, ex, st, True)
            if group:
                row = row_of("", group)
                labels.append(f"{ex}\n{st}")
                success.append(100 * row.success)
                errors.append(1000 * row.true_error_median_m)
    x = np.arange(len(labels))
    axes[0].bar(x, success, color="tab:blue")
    axes[0].set_xticks(x, labels, fontsize=7)
    axes[0].set_ylabel("success % (all scenarios, seed 0)")
    ax2 = axes[0].twinx()
    ax2.plot(x, errors, "o", color="tab:red")
    ax2.set_ylabel("final error mm (median, true pose)", color="tab:red")
    axes[0].set_title("executor x strategy")
    for i, ex in enumerate(("mpc", "multi_step")):
        for j, on in enumerate((True, False)):
            group = _group(results, ex, "chained", on)
            if group:
                at, height = 2 * i + j * 0.8, float(np.median([r.pushes for r in group]))
                label = ("reuse on" if on else "reuse off") if i == 0 else None
                axes[1].bar(at, height, width=0.7, color="tab:green" if on else "tab:gray", label=label)
                share = 100 * float(np.mean([r.reached for r in group]))
                axes[1].text(at, height, f"{share:.0f} %", ha="center", va="bottom")
    axes[1].set_xticks([0.4, 2.4], ["MPC", "multi-step MPC"])
    axes[1].set_ylabel("pushes used (median); label: success")
    axes[1].set_title("plan reuse (chained)")
    axes[1].legend()
    times = [[t for r in results if r.run.strategy == st for t in r.solve_times_s] for st in STRATEGIES]
    axes[2].boxplot([t or [0.0] for t in times], tick_labels=list(STRATEGIES), showfliers=True)
    axes[2].set_yscale("log")
    axes[2].set_ylabel("seconds per OMPL solve")
    axes[2].set_title("planning time per solve")
    fig.tight_layout()
    target = out / "executions.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target


def write_plan_report(lab: LabConfig, results_file: Path, artifact: Path | None, out: Path) -> list[Path]:
    from services.tools.plan_bench.bench_output import read_results

    meta, results = read_results(results_file)
    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    artifact = artifact or Path(str(meta["model"]))
    definitions = meta.get("scenario_definitions")
    # the scenarios the bench ran (a scenarios file's, too); older results files: the lab_config's
    scenarios = (
        tuple(PlanScenario.model_validate(d) for d in definitions) if isinstance(definitions, list) else cfg.scenarios
    )
    out.mkdir(parents=True, exist_ok=True)
    figures = []
    tree_scenario = next((s for s in scenarios if s.has_obstacles), scenarios[0] if scenarios else None)
    if tree_scenario is not None:
        figures.append(tree_figure(lab, cfg, tree_scenario, artifact, out))
    trajectories = trajectories_figure(lab, cfg, scenarios, results, out)
    if trajectories is not None:
        figures.append(trajectories)
    figures.append(comparison_figure(results, out))
    return figures
