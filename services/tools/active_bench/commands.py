"""`pushlab bench active`: random against uncertainty-driven exploration with online learning, same budget, same
seeds and process noise, on the in-process cell; learning curves on one held-out set of random pushes."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.runtime.commands import Command, print_error, whole_number
from services.runtime.goal_line import goal_argument, goal_of
from services.tools.active_bench.active_figures import ACTIVE_LIMITS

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
    goal_argument(p, ACTIVE_LIMITS)


def _run(args: argparse.Namespace, console: Console) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from services.tools.active_bench.active_bench import checkpoints, run_active_bench
    from services.tools.active_bench.active_figures import curve_of, judge
    from services.tools.active_bench.active_report import curves_plot, curves_table, offline_line, runs_table
    from services.tools.active_bench.active_run import learner_config

    goal = goal_of(args, ACTIVE_LIMITS)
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
    out = Path(args.out) if args.out else Path(lab.lab.runs_dir) / time.strftime("active-%Y%m%d-%H%M%S")
    seeds = list(range(1, args.seeds + 1))
    console.print(
        f"{len(seeds)} seeds x {', '.join(args.strategies)}: {args.pushes} pushes each on the in-process cell "
        f"(process noise by seed, the true pose after each push), model {online.model} trained at "
        f"{', '.join(map(str, points))} pushes; held-out set: {args.test_pushes} random pushes; "
        f"{args.workers} worker(s)"
    )
    started = time.perf_counter()
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    ) as bars:
        tasks: dict[str, object] = {}

        def progress(key: str, done: int, total: int) -> None:
            if key not in tasks:
                tasks[key] = bars.add_task(key, total=total)
            bars.update(tasks[key], completed=done)  # type: ignore[arg-type]

        try:
            runs = run_active_bench(
                args.config, out, args.strategies, seeds, args.pushes, args.test_pushes, points, args.workers,
                not args.no_offline_check, progress,
            )  # fmt: skip
        except FileExistsError as exc:
            print_error(console, str(exc))
            return 2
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
    console.print(goal.line(goal.text(), detail), soft_wrap=True, highlight=False)
    return goal.exit_code


COMMANDS = (
    Command(
        "active",
        "random vs uncertainty-driven exploration with online learning: pushes to a test error",
        _run,
        _arguments,
        group="bench",
    ),
)
