"""`pushlab bench active`: random against uncertainty-driven exploration with online learning, same budget, same
seeds and process noise, on the in-process cell; learning curves on one held-out set of random pushes."""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.runtime.commands import Command, number, print_error, whole_number
from services.runtime.goal_line import Goal, goal_argument, goal_of
from services.tools.active_bench.active_figures import ACTIVE_LIMITS, EXPLORATION_LIMITS

if TYPE_CHECKING:
    from services.tools.active_bench.active_run import RunResult

STRATEGIES = ("random", "coverage", "uncertainty")


def _strategies(text: str) -> tuple[str, ...]:
    chosen = tuple(s.strip() for s in text.split(",") if s.strip())
    unknown = sorted(set(chosen) - set(STRATEGIES))
    if unknown or not chosen:
        raise argparse.ArgumentTypeError(f"strategies are a comma list of {', '.join(STRATEGIES)} (got {text!r})")
    return chosen


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--pushes", type=whole_number(10, 100_000), default=1000, help="each run's budget")
    p.add_argument("--seeds", type=whole_number(1, 100), default=3, help="runs a strategy (seeds 1..N)")
    p.add_argument("--strategies", type=_strategies, default=("random", "uncertainty"),
                   help=f"comma list of {', '.join(STRATEGIES)} (default: random,uncertainty)")  # fmt: skip
    p.add_argument("--test-pushes", type=whole_number(10, 100_000), default=300, help="the held-out random pushes")
    p.add_argument("--first", type=whole_number(10, 100_000), default=None,
                   help="pushes before the first version (default: [online] first_after_count)")  # fmt: skip
    p.add_argument("--every", type=whole_number(1, 100_000), default=None,
                   help="pushes between versions (default: [online] every_count)")  # fmt: skip
    p.add_argument("--workers", type=whole_number(1, 64), default=2, help="runs at a time (one core each)")
    p.add_argument("--no-offline-check", action="store_true",
                   help="skip training an offline twin of each announced version (half the training time)")  # fmt: skip
    p.add_argument("--out", default=None, help="results folder (default: runs/active-<date>-<time>)")
    p.add_argument("--from", dest="from_dir", default=None,
                   help="judge the exploration runs saved in this folder (no new ones); the planning part runs "
                   "there if it has not")  # fmt: skip
    p.add_argument("--no-planning", action="store_true", help="leave out the planning part")
    p.add_argument("--resume", action="store_true", help="finish a stopped bench in --out (its finished runs kept)")
    p.add_argument("--plan-seeds", type=whole_number(1, 1000), default=5, help="planning runs a scenario and side")
    p.add_argument("--plan-clearance-m", type=number(0, 0.2), default=0.0,
                   help="the planning sides' base clearance (small enough that the fixed one collides)")  # fmt: skip
    goal_argument(p, ACTIVE_LIMITS)


def _run(args: argparse.Namespace, console: Console) -> int:

    from services.tools.active_bench.active_bench import RESULTS_FILE, checkpoints, read_results
    from services.tools.active_bench.active_figures import curve_of, judge
    from services.tools.active_bench.active_report import curves_plot, curves_table, offline_line, runs_table
    from services.tools.active_bench.active_run import learner_config

    goal = goal_of(args, EXPLORATION_LIMITS if args.no_planning else ACTIVE_LIMITS)
    if not console.is_terminal and console.width < 130:  # a log file: room for the tables' columns
        console = Console(file=console.file, width=130)
    lab = load_lab_config(args.config)
    online = learner_config(lab).online
    first, every = args.first or online.first_after_count, args.every or online.every_count
    try:
        points = checkpoints(args.pushes, min(first, args.pushes), every)
    except ValueError as exc:
        print_error(console, str(exc))
        return 2
    started = time.perf_counter()
    if args.from_dir:
        out = Path(args.from_dir)
        try:
            meta, runs = read_results(out / RESULTS_FILE)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print_error(console, f"{out / RESULTS_FILE}: {exc}")
            return 2
        args.pushes, args.strategies = int(meta["pushes"]), tuple(meta["strategies"])
        console.print(f"the exploration runs of {out}: {len(runs)} runs, {args.pushes} pushes each")
    else:
        out = Path(args.out) if args.out else Path(lab.lab.runs_dir) / time.strftime("active-%Y%m%d-%H%M%S")
        explored = _explore_runs(args, out, points, online.model, console)
        if explored is None:
            return 2
        runs = explored
    curves = [curve_of(s, runs) for s in args.strategies]
    console.print(curves_table(curves))
    console.print(runs_table(runs))
    if not args.no_offline_check:
        console.print(offline_line(runs))
    for c in curves:
        if c.pushes and c.strategy != "random":
            random = curve_of("random", runs)
            if random.pushes:
                reach = c.pushes_to_reach(random.final_m)
                console.print(f"{c.strategy}: random's final {random.final_m * 1000:.2f} mm reached at "
                              f"{reach if reach is not None else 'no checkpoint'} pushes")  # fmt: skip
    console.print(f"figure: {curves_plot(runs, args.strategies, out / 'learning_curves.png')}")
    console.print(f"results: {out / 'active.json'}; {time.perf_counter() - started:.0f} s")
    detail = judge(runs, args.pushes, goal, not args.no_offline_check)
    if not args.no_planning:
        detail += "; " + _planning(args, out, console, goal)
    console.print(goal.line(goal.text(), detail), soft_wrap=True, highlight=False)
    return goal.exit_code


@contextlib.contextmanager
def _bars(console: Console, title: Callable[[str], str] = lambda key: key) -> Iterator[Callable[[str, int, int], None]]:
    """A progress callback (key, done, total) drawing one bar per key, titled `title(key)`."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    ) as bars:
        tasks: dict[str, TaskID] = {}

        def progress(key: str, done: int, total: int) -> None:
            if key not in tasks:
                tasks[key] = bars.add_task(title(key), total=total)
            bars.update(tasks[key], completed=done)

        yield progress


def _explore_runs(
    args: argparse.Namespace, out: Path, points: tuple[int, ...], model: str, console: Console
) -> list[RunResult] | None:
    from services.tools.active_bench.active_bench import run_active_bench

    seeds = list(range(1, args.seeds + 1))
    console.print(
        f"{len(seeds)} seeds x {', '.join(args.strategies)}: {args.pushes} pushes each on the in-process cell "
        f"(process noise by seed, the true pose after each push), model {model} trained at "
        f"{', '.join(map(str, points))} pushes; held-out set: {args.test_pushes} random pushes; "
        f"{args.workers} worker(s)"
    )
    with _bars(console) as progress:
        try:
            return run_active_bench(
                args.config, out, args.strategies, seeds, args.pushes, args.test_pushes, points, args.workers,
                not args.no_offline_check, progress, resume=args.resume,
            )  # fmt: skip
        except FileExistsError as exc:
            print_error(console, str(exc))
            return None


def _planning(args: argparse.Namespace, out: Path, console: Console, goal: Goal) -> str:
    from services.tools.active_bench.active_report import planning_misses, planning_table
    from services.tools.active_bench.planning_part import announced_model, judge_planning, run_planning_part

    source = min((p for p in out.glob("uncertainty-seed*") if p.is_dir()), default=None)
    if source is None:
        goal.require("planning part run", False, "no uncertainty run to take a model from")
        return "no planning"
    artifact = announced_model(source / "models")
    clearance = args.plan_clearance_m
    console.print(
        f"planning: model {artifact.name} (announced last in {source.name}); obstacle scenarios x {args.plan_seeds} "
        f"seeds, multi-step MPC + chained, base clearance {clearance * 1000:g} mm, fixed vs spread-aware"
    )
    with _bars(console, lambda side: f"planning, {side} clearance") as progress:
        fixed, aware = run_planning_part(args.config, out / "planning", artifact, clearance, args.plan_seeds,
                                         args.workers, progress)  # fmt: skip
    console.print(planning_table((fixed, aware)))
    for line in planning_misses((fixed, aware)):
        console.print(f"  {line}", highlight=False)
    return judge_planning(fixed, aware, clearance, goal)


COMMANDS = (
    Command(
        "active",
        "random vs uncertainty-driven exploration with online learning: pushes to a test error",
        _run,
        _arguments,
        group="bench",
    ),
)
