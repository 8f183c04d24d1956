"""`pushlab explore` (a lab session of one robot or a farm exploring into a dataset) and `pushlab bench
explore` (pushes per hour against the in-process floor)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.explorer.commands import print_counts
from services.runtime.commands import Command, number, print_error, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of

EXPLORE_LIMITS = (
    Limit("pushes_per_hour", "one robot >= {limit} pushes/h", 10_000, at_most=False),
    Limit("floor_ratio", "<= {limit}x the in-process floor", 1.5),
    Limit("farm_speedup", "a farm >= {limit}x one robot", 1.5, at_most=False),
)


def _explore_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--pushes", type=whole_number(1, 10_000_000), required=True, help="samples the dataset should hold")
    p.add_argument("--out", required=True, help="dataset folder (continued if it exists)")
    p.add_argument("--robots", type=whole_number(1, 32), default=None, help="default: [farm] robots_count")
    p.add_argument("--protocol", type=whole_number(1, 4), default=None, help="thesis table 3.1; default: config")
    p.add_argument(
        "--real-time-factor",
        type=number(0, 1000),
        default=0.0,
        help="sim speed: 0 = as fast as the machine allows (default), 1 = real time",
    )
    p.add_argument("--seed", type=whole_number(0, 2**31), default=1)


def _explore(args: argparse.Namespace, console: Console) -> int:
    from protocols.push_dataset import DatasetFormatError
    from services.tools.exploration.exploration_run import plan_robot_labs, run_exploration

    lab = load_lab_config(args.config)
    robots = args.robots or lab.farm.robots_count
    dataset = Path(args.out)
    work = Path(lab.lab.runs_dir) / f"explore-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        labs, have = plan_robot_labs(
            lab,
            dataset,
            args.pushes,
            robots,
            work,
            protocol=args.protocol,
            real_time_factor=args.real_time_factor,
            seed=args.seed,
        )
    except (ValueError, DatasetFormatError) as exc:
        print_error(console, str(exc), "explore")
        return 2
    if have >= args.pushes:
        console.print(f"{dataset} already holds {have} samples (asked for {args.pushes}): nothing to do")
        return 0
    console.print(
        f"exploring into {dataset} ({have} samples so far) with {robots} robot(s): "
        + ", ".join(f"{r.robot_id} at {r.lab.services['robot'].arm_host}" for r in labs)  # type: ignore[attr-defined]
        + f"; lab files in {work}"
    )
    outcome = run_exploration(labs, dataset, args.pushes, console)
    print_counts(outcome.counts, console)
    console.print(
        f"{outcome.samples}/{outcome.wanted} samples; {outcome.pushes_per_hour:,.0f} pushes per hour after start-up; "
        f"sessions: {', '.join(str(s) for s in outcome.sessions)}"
    )
    return 0 if outcome.samples >= outcome.wanted else 1


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pushes", type=whole_number(10, 100_000), default=150, help="one robot's pushes")
    p.add_argument("--farm-pushes", type=whole_number(10, 100_000), default=200, help="the farm's pushes")
    p.add_argument("--floor-pushes", type=whole_number(5, 100_000), default=60, help="in-process pushes")
    p.add_argument("--robots", type=whole_number(1, 8), default=2, help="farm size (1: no farm run)")
    goal_argument(p, EXPLORE_LIMITS)


def _bench(args: argparse.Namespace, console: Console) -> int:
    from services.tools.exploration import explore_bench as eb

    result = eb.run_explore_bench(
        args.pushes, args.farm_pushes, args.floor_pushes, args.robots, console,
        progress=lambda s: console.print(f"[dim]{s}[/]"),
    )  # fmt: skip
    table = Table(title="exploration: pushes per wall-clock hour (start-up excluded), this machine")
    for col in ("mode", "pushes", "pushes/h", "s/push"):
        table.add_column(col, justify="right")
    rows = [("in-process floor (no bus, RTDE or processes)", len(result.floor.seconds_per_sample),
             result.floor.pushes_per_hour)]  # fmt: skip
    rows.append(("full pipeline, 1 robot (all processes, MCAP)", result.one.samples, result.one.pushes_per_hour))
    if result.farm is not None:
        rows.append((f"full pipeline, farm of {result.robots}", result.farm.samples, result.farm.pushes_per_hour))
    for name, n, rate in rows:
        table.add_row(name, str(n), f"{rate:,.0f}", f"{3600 / rate:.3f}" if rate else "-")
    console.print(table)
    console.print(
        f"pipeline / floor: {result.floor_ratio:.2f}x slower; farm / one robot: {result.farm_speedup:.2f}x; "
        f"MCAP recorded: {result.recorded_bytes / 1e6:.0f} MB; floor interventions {result.floor.interventions}; "
        f"thesis: about 450 pushes per hour on the real robot"
    )
    goal = goal_of(args, EXPLORE_LIMITS)
    result.judge(goal)
    title = goal.text() if result.farm else "; ".join(goal.words(k) for k in ("pushes_per_hour", "floor_ratio"))
    console.print(goal.line(title), soft_wrap=True)
    return goal.exit_code


COMMANDS = (
    Command(
        "explore", "autonomous push exploration into a dataset (one robot or a farm)", _explore, _explore_arguments
    ),
    Command(
        "explore",
        "exploration pushes per hour: full pipeline vs in-process floor, one robot and a farm",
        _bench,
        _bench_arguments,
        group="bench",
    ),
)
