"""The explorer's commands: `pushlab explore` (a dataset by autonomous exploration, one robot or a farm),
`pushlab report explore` (the thesis's figures 5.1-5.3 from a dataset) and `pushlab bench explore`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.commands import Command, number, print_error, whole_number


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
    from services.explorer.exploration_run import plan_robot_labs, run_exploration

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
    except ValueError as exc:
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
    _print_counts(outcome.counts, console)
    console.print(
        f"{outcome.samples}/{outcome.wanted} samples; {outcome.pushes_per_hour:,.0f} pushes per hour after start-up; "
        f"sessions: {', '.join(str(s) for s in outcome.sessions)}"
    )
    return 0 if outcome.samples >= outcome.wanted else 1


def _print_counts(counts: dict[str, int], console: Console) -> None:
    table = Table(title="dataset counts", title_justify="left")
    table.add_column("count")
    table.add_column("value", justify="right")
    for key in sorted(counts):
        table.add_row(key, str(counts[key]))
    console.print(table)


def _report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder")
    p.add_argument("--out", default=None, help="report folder (default: <dataset>/report)")


def _report(args: argparse.Namespace, console: Console) -> int:
    from protocols.push_dataset import DatasetFormatError
    from services.explorer.report import write_explore_report

    try:
        figures, counts = write_explore_report(Path(args.dataset), Path(args.out) if args.out else None)
    except DatasetFormatError as exc:
        print_error(console, str(exc), "report explore")
        return 2
    _print_counts(counts, console)
    for f in figures:
        console.print(f"wrote {f}")
    return 0


COMMANDS = (
    Command(
        "explore", "autonomous push exploration into a dataset (one robot or a farm)", _explore, _explore_arguments
    ),
    Command("explore", "figures 5.1-5.3 of the thesis from a push dataset", _report, _report_arguments, group="report"),
)
