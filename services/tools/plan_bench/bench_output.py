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

from services.planner.config import PlanScenario
from services.runtime.goal_line import Goal
from services.tools.plan_bench.plan_bench import (
    SIZES,
    BenchSize,
    Row,
    RunResult,
    bench_runs,
    combination_rows,
    judge,
    obstacle_runs,
    row_of,
    run_bench,
)

RESULTS_FILE = "plan_runs.json"


def rows_table(title: str, rows: list[Row]) -> Table:
    t = Table(title=title, title_justify="left")
    # short headers: the table fits 80 columns (a log, a CI page); the caption says what they are
    columns = ("executor / strategy", "runs", "ok %", "cam %", "pushes", "err mm", "coll", "plans", "kept", "med s",
               "p95 s", "solve p95")  # fmt: skip
    for col in columns:
        t.add_column(col, justify="left" if col.startswith("executor") else "right", no_wrap=True)
    t.caption = (
        "ok: reached by the true pose; cam: by the camera's (the executor's verdict); pushes and err: medians (err: "
        "the true pose vs the goal); coll: collisions of any part with an obstacle or the table, the box off the "
        "table; kept: plans reused; med/p95: seconds per plan (all its attempts); solve p95: per OMPL solve"
    )
    for r in rows:
        t.add_row(
            r.label, str(r.runs), f"{100 * r.success:.0f}", f"{100 * r.camera_success:.0f}", f"{r.pushes_median:.0f}",
            f"{1000 * r.true_error_median_m:.1f}", str(r.collisions), str(r.plans), str(r.reused),
            f"{r.plan_median_s:.2f}", f"{r.plan_p95_s:.2f}", f"{r.solve_p95_s:.2f}",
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
    console.print(rows_table("obstacle scenarios", combination_rows(results, obstacles_only=True)))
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


def load_scenarios_file(path: Path) -> tuple[PlanScenario, ...]:
    """`[[scenarios]]` tables, each a PlanScenario (name, kind, start, goal, obstacles), from a TOML file."""
    import tomllib

    from pydantic import ValidationError

    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot read a scenarios file: {exc}") from None
    tables = raw.get("scenarios")
    if not isinstance(tables, list) or not tables:
        raise ValueError(f"{path}: no [[scenarios]] tables")
    out = []
    for i, table in enumerate(tables):
        try:
            out.append(PlanScenario.model_validate(table))
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            raise ValueError(f"{path}: scenarios[{i}].{where}: {first['msg']}") from None
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: scenario names must be unique: {names}")
    return tuple(out)


def run_plan_bench(
    config_path: str,
    artifact: Path | None,
    full: bool,
    workers: int,
    out: Path,
    console: Console,
    goal: Goal,
    *,
    seeds: int | None = None,
    goal_seeds: int | None = None,
    scenarios: list[str] | None = None,
    scenarios_file: Path | None = None,
) -> int:
    from lab_config import load_lab_config
    from services.planner.config import PlannerConfig
    from services.tools.plan_bench.fixture_model import train_fixture_model

    lab = load_lab_config(config_path)
    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    if not console.is_terminal and console.width < 130:  # a log file: room for the tables' columns
        console = Console(file=console.file, width=130)
    available = load_scenarios_file(scenarios_file) if scenarios_file else cfg.scenarios
    chosen = available
    if scenarios is not None:
        unknown = sorted(set(scenarios) - {s.name for s in available})
        if unknown:
            raise ValueError(f"unknown scenario(s) {unknown}; there are: {[s.name for s in available]}")
        chosen = tuple(s for s in available if s.name in scenarios)
    if not chosen:
        raise ValueError(f"{scenarios_file or config_path}: no scenarios to run")
    if artifact is None:
        with console.status("training N2 on the repository's 400-push fixture (about 10 s)"):
            artifact = train_fixture_model(out / "model")
    size = SIZES["full" if full else "default"]
    size = BenchSize(seeds or size.seeds, max(goal_seeds or size.goal_seeds, seeds or size.seeds))
    runs = bench_runs(chosen, size)
    console.print(
        f"model {artifact.name}; {len(chosen)} scenarios ({sum(s.has_obstacles for s in chosen)} with obstacles)"
        f"{f' from {scenarios_file}' if scenarios_file else ''}; {len(runs)} executions against the in-process sim "
        f"(process noise on, tag localisation on rendered frames) in {workers} worker process(es)"
    )
    t0 = time.perf_counter()
    definitions = [s.model_dump(mode="json") for s in chosen]
    with Progress(
        TextColumn("[bold]executions[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[note]}"),
        TimeElapsedColumn(), console=console,
    ) as progress:  # fmt: skip
        task = progress.add_task("runs", total=len(runs), note="")
        done: list[RunResult] = []

        def on_done(batch: list[RunResult]) -> None:
            done.extend(batch)
            partial = {"model": str(artifact), "partial": True, "scenario_definitions": definitions}
            write_results(out, done, partial)  # a stopped bench keeps its runs
            ok = sum(r.reached for r in done)
            progress.update(task, advance=len(batch), note=f"reached {ok}/{len(done)} (true pose)")

        results = run_bench(config_path, artifact, chosen, runs, workers, on_done)
    wall = time.perf_counter() - t0
    meta = {"model": str(artifact), "seeds": size.seeds, "goal_seeds": size.goal_seeds,
            "scenarios": [s.name for s in chosen], "scenario_definitions": definitions, "wall_s": wall}  # fmt: skip
    path = write_results(out, results, meta)
    print_tables(console, results)
    console.print(f"{len(results)} executions in {wall:.0f} s; results: {path}")
    if obstacle_runs(results):
        detail = judge(results, goal)
    else:
        goal.require("obstacle scenarios run", False, "no scenario with obstacles was run")
        detail = ""
    console.print(goal.line(goal.text(), detail), soft_wrap=True)
    return goal.exit_code
