"""`pushlab bench active`'s tables and figure: the learning curves (mean and spread over seeds, against pushes),
the line of random exploration's final error, and each run's figures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rich.table import Table

from services.tools.active_bench.active_figures import Curve, curve_of, online_offline_ratios
from services.tools.active_bench.active_run import RunResult
from services.tools.active_bench.planning_part import BOX_OBSTACLE, PlanningSide


def curves_table(curves: Sequence[Curve]) -> Table:
    table = Table(title="announced version's SE(2) error on the held-out random pushes, mm (mean +- std over seeds)")
    table.add_column("pushes", justify="right")
    for c in curves:
        table.add_column(f"{c.strategy} ({c.seeds} seeds)", justify="right")
    checkpoints = sorted({n for c in curves for n in c.pushes})
    for n in checkpoints:
        cells = []
        for c in curves:
            i = c.pushes.index(n) if n in c.pushes else None
            cells.append("" if i is None else f"{c.mean_m[i] * 1000:.2f} +- {c.std_m[i] * 1000:.2f}")
        table.add_row(str(n), *cells)
    return table


def runs_table(runs: Sequence[RunResult]) -> Table:
    table = Table(title="runs")
    for col in ("strategy", "seed", "pushes", "model-chosen", "kept", "final mm", "offline mm", "emptiest cell",
                "yaw bin", "push s", "train s", "resets", "refused"):  # fmt: skip
        table.add_column(col, justify="right")
    for r in runs:
        last = r.points[-1] if r.points else None
        offline = next((p.offline_test_m for p in reversed(r.points) if p.offline_test_m is not None), None)
        table.add_row(
            r.strategy, str(r.seed), str(r.pushes), str(r.model_choices),
            f"{sum(p.accepted for p in r.points)}/{len(r.points)}",
            f"{last.announced_test_m * 1000:.2f}" if last else "",
            f"{offline * 1000:.2f}" if offline is not None else "",
            f"{r.min_cell_share:.1%}", f"{r.min_yaw_bin_ratio:.2f}x", f"{r.push_s:.0f}", f"{r.train_s:.0f}",
            str(r.interventions), str(r.refused),
        )  # fmt: skip
    return table


def offline_line(runs: Sequence[RunResult]) -> str:
    ratios = online_offline_ratios(runs)
    if not ratios:
        return "online vs offline: no announced version had an offline twin"
    return (f"online vs offline on the same pushes ({len(ratios)} announced versions): median "
            f"{sorted(ratios)[len(ratios) // 2]:.3f}x, worst {max(ratios):.3f}x, best {min(ratios):.3f}x")  # fmt: skip


def curves_plot(runs: Sequence[RunResult], strategies: Sequence[str], path: Path) -> Path:
    """Error against pushes, one line a strategy (mean over seeds) with a band of one std and each seed faint;
    random's final error dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for strategy in strategies:
        c = curve_of(strategy, runs)
        if not c.pushes:
            continue
        mean, std = np.array(c.mean_m) * 1000, np.array(c.std_m) * 1000
        (line,) = ax.plot(c.pushes, mean, marker="o", label=f"{strategy} (mean of {c.seeds} seeds)")
        ax.fill_between(c.pushes, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        for r in runs:
            if r.strategy == strategy:
                ax.plot([p.pushes for p in r.points], [p.announced_test_m * 1000 for p in r.points],
                        color=line.get_color(), alpha=0.25, linewidth=0.8)  # fmt: skip
        if strategy == "random":
            ax.axhline(c.final_m * 1000, color=line.get_color(), linestyle="--", linewidth=0.8,
                       label=f"random's final {c.final_m * 1000:.2f} mm")  # fmt: skip
    ax.set_xlabel("pushes explored")
    ax.set_ylabel("SE(2) error on held-out random pushes [mm]")
    ax.set_title("learning curves: the announced model version after each checkpoint")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def planning_table(sides: Sequence[PlanningSide]) -> Table:
    table = Table(title="obstacle scenarios, multi-step MPC + chained, by the true pose")
    for col in ("clearance", "runs", "reached", "box-obstacle contacts", "all collisions", "median pushes",
                "fallback plans"):  # fmt: skip
        table.add_column(col, justify="right")
    for side in sides:
        pushes = sorted(r.pushes for r in side.runs)
        fallback = sum(r.fallback_plans for r in side.runs)
        table.add_row(
            side.name, str(len(side.runs)), f"{side.reached} ({side.success:.0%})", str(side.box_contacts),
            str(side.collisions), str(pushes[len(pushes) // 2]) if pushes else "",
            f"{fallback} in {sum(r.fallback_plans > 0 for r in side.runs)} runs",
        )  # fmt: skip
    return table


def planning_misses(sides: Sequence[PlanningSide]) -> list[str]:
    """One line per execution that did not reach the goal or touched an obstacle: which, and why."""
    lines = []
    for side in sides:
        for r in side.runs:
            contacts = r.collisions_by_kind.get(BOX_OBSTACLE, 0)
            if r.reached and not contacts:
                continue
            verdict = "reached" if r.reached else f"not reached ({r.reason or 'not within the goal threshold'})"
            lines.append(f"{side.name} {r.run.scenario} seed {r.run.seed}: {verdict}, {r.pushes} pushes, true error "
                         f"{r.true_error * 1000:.0f} mm, {contacts} box-obstacle contacts, {r.fallback_plans} "
                         "fallback plans")  # fmt: skip
    return lines
