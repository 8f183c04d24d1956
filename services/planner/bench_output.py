"""`pushlab bench plan` from start to goal line: the model, the runs in worker processes behind a progress bar,
the tables (every strategy x executor; obstacle scenarios alone; open vs closed loop; plan reuse) and the
results file the report reads."""

from __future__ import annotations

import json
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from services.planner.plan_bench import (
    GOAL_TEXT,
    SIZES,
    BenchSize,
    Row,
    RunResult,
    bench_runs,
    combination_rows,
    goal_verdict,
    obstacle_runs,
    row_of,
    run_bench,
)

RESULTS_FILE = "plan_runs.json"


def rows_table(title: str, rows: list[Row]) -> Table:
    t = Table(title=title, title_justify="left")
    # short headers: the table fits 80 columns (a log, a CI page); the caption says what they are
    for col in ("executor / strategy", "runs", "ok %", "pushes", "err mm", "coll", "solves", "kept", "med s", "p95 s"):
        t.add_column(col, justify="left" if col.startswith("executor") else "right", no_wrap=True)
    t.caption = (
        "pushes and err: medians (err: the true pose vs the goal); coll: box-obstacle contacts; kept: plans "
        "reused; med/p95: seconds per OMPL solve"
    )
    for r in rows:
        t.add_row(
            r.label, str(r.runs), f"{100 * r.success:.0f}", f"{r.pushes_median:.0f}",
            f"{1000 * r.true_error_median_m:.1f}", str(r.collisions), str(r.solves), str(r.reused),
            f"{r.solve_median_s:.2f}", f"{r.solve_p95_s:.2f}",
        )  # fmt: skip
    return t


def write_results(out: Path, results: list[RunResult], meta: dict[str, object]) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / RESULTS_FILE
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"meta": meta, "runs": [r.as_json() for r in results]}))
    tmp.replace(path)
    return path


def read_results(path: Path) -> tuple[dict[str, object], list[RunResult]]:
    try:
        raw = json.loads(path.read_text())
        return raw["meta"], [RunResult.from_json(r) for r in raw["runs"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path} is not a plan bench results file: {exc}") from None


def print_tables(console: Console, results: list[RunResult]) -> None:
    console.print(rows_table("all scenarios (final error: the true pose vs the goal)", combination_rows(results)))
    console.print(
        rows_table(
            "obstacle scenarios (around an obstacle, through a gap)", combination_rows(results, ("obstacle", "gap"))
        )
    )
    loop = [
        row_of("open loop / chained", [r for r in results if r.run.executor == "open_loop"]),
        row_of(
            "multi-step MPC / chained",
            [
                r
                for r in results
                if (r.run.executor, r.run.strategy, r.run.reuse) == ("multi_step", "chained", True)
                and r.run.group != "goal"  # the seeds the open-loop runs have
            ],
        ),
    ]
    console.print(rows_table("open vs closed loop (thesis figure 5.13), the same scenarios and seeds", loop))
    reuse = []
    for ex in ("mpc", "multi_step"):
        for on in (True, False):
            group = [
                r for r in results
                if (r.run.executor, r.run.strategy, r.run.reuse) == (ex, "chained", on) and r.run.group != "goal"
            ]  # fmt: skip
            reuse.append(row_of(f"{ex} / chained / reuse {'on' if on else 'off'}", group))
    console.print(rows_table("plan reuse (thesis chapter 6: consecutive plans agree)", reuse))


def run_plan_bench(
    config_path: str,
    artifact: Path | None,
    full: bool,
    workers: int,
    out: Path,
    console: Console,
    *,
    seeds: int | None = None,
    goal_seeds: int | None = None,
    scenarios: list[str] | None = None,
) -> int:
    from lab_config import load_lab_config
    from services.planner.config import PlannerConfig
    from services.planner.planner_model import train_fixture_model

    lab = load_lab_config(config_path)
    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    if not console.is_terminal and console.width < 120:  # a log file: room for the tables' columns
        console = Console(file=console.file, width=120)
    if artifact is None:
        with console.status("training N2 on the repository's 400-push fixture (about 10 s)"):
            artifact = train_fixture_model(out / "model")
    size = SIZES["full" if full else "default"]
    size = BenchSize(seeds or size.seeds, max(goal_seeds or size.goal_seeds, seeds or size.seeds))
    chosen = cfg.scenarios
    if scenarios is not None:
        unknown = sorted(set(scenarios) - {s.name for s in cfg.scenarios})
        if unknown:
            raise ValueError(f"unknown scenario(s) {unknown}; configured: {[s.name for s in cfg.scenarios]}")
        chosen = tuple(s for s in cfg.scenarios if s.name in scenarios)
    if not chosen:
        raise ValueError(f"{config_path}: no [[services.planner.scenarios]] to run")
    runs = bench_runs(chosen, size)
    console.print(
        f"model {artifact.name}; {len(chosen)} scenarios; {len(runs)} executions against the in-process sim "
        f"(process noise on, tag localisation on rendered frames) in {workers} worker process(es)"
    )
    t0 = time.perf_counter()
    with Progress(
        TextColumn("[bold]executions[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[note]}"),
        TimeElapsedColumn(), console=console,
    ) as progress:  # fmt: skip
        task = progress.add_task("runs", total=len(runs), note="")
        done: list[RunResult] = []

        def on_done(batch: list[RunResult]) -> None:
            done.extend(batch)
            write_results(out, done, {"model": str(artifact), "partial": True})  # a stopped bench keeps its runs
            ok = sum(r.reached for r in done)
            progress.update(task, advance=len(batch), note=f"reached {ok}/{len(done)}")

        results = run_bench(config_path, artifact, runs, workers, on_done)
    wall = time.perf_counter() - t0
    meta = {"model": str(artifact), "seeds": size.seeds, "goal_seeds": size.goal_seeds,
            "scenarios": [s.name for s in chosen], "wall_s": wall}  # fmt: skip
    path = write_results(out, results, meta)
    print_tables(console, results)
    console.print(f"{len(results)} executions in {wall:.0f} s; results: {path}")
    met, detail = goal_verdict(results, cfg.goal_threshold_m)
    if not obstacle_runs(results):
        detail = "no obstacle scenario in [services.planner].scenarios"
    console.print(f"{GOAL_TEXT}: {'met' if met else 'NOT met'} ({detail})", soft_wrap=True)
    return 0
