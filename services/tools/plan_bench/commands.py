"""`pushlab bench plan` (planning and closed-loop execution on the sim's scenarios, judged by the true pose)
and `pushlab report plans` (its figures)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command, print_error, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of

PLAN_LIMITS = (
    Limit("success_ratio", "multi-step MPC + chained >= {limit} success by the true pose", 0.97, at_most=False),
    Limit("collisions", "at most {limit} collisions of any part", 0),
    Limit("plan_median_s", "time per plan median <= {limit} s", 1.0),
    Limit("plan_p95_s", "p95 <= {limit} s (all attempts of a plan together), on obstacle scenarios", 5.0),
)


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--model", default=None, help="model artifact folder (default: N2 trained on the fixture)")
    p.add_argument("--full", action="store_true", help="5 seeds per combination and 50 per obstacle scenario")
    p.add_argument("--seeds", type=whole_number(1, 1000), default=None, help="seeds per combination (overrides)")
    p.add_argument("--goal-seeds", type=whole_number(1, 10_000), default=None, help="multi-step + chained seeds")
    p.add_argument("--scenarios", default=None, help="comma-separated scenario names (default: all of them)")
    p.add_argument(
        "--scenarios-file",
        default=None,
        help="a TOML file of [[scenarios]] (name, kind, start, goal, obstacles) instead of the lab_config's",
    )
    p.add_argument("--workers", type=whole_number(1, 64), default=2, help="worker processes (default 2)")
    p.add_argument("--out", default="runs/bench-plan", help="results folder (default runs/bench-plan)")
    goal_argument(p, PLAN_LIMITS)


def _bench(args: argparse.Namespace, console: Console) -> int:
    from protocols.model_artifact import ArtifactFormatError
    from services.tools.plan_bench.bench_output import run_plan_bench

    try:
        return run_plan_bench(
            args.config, Path(args.model) if args.model else None, args.full, args.workers, Path(args.out), console,
            goal_of(args, PLAN_LIMITS), seeds=args.seeds, goal_seeds=args.goal_seeds,
            scenarios=[n.strip() for n in args.scenarios.split(",")] if args.scenarios else None,
            scenarios_file=Path(args.scenarios_file) if args.scenarios_file else None,
        )  # fmt: skip
    except (ArtifactFormatError, ValueError) as exc:
        print_error(console, str(exc), "bench plan")
        return 2


def _report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--runs", default="runs/bench-plan/plan_runs.json", help="a `pushlab bench plan` results file")
    p.add_argument("--model", default=None, help="model artifact for the trees (default: the bench's)")
    p.add_argument("--out", default=None, help="report folder (default: report/ beside the results file)")


def _report(args: argparse.Namespace, console: Console) -> int:
    from lab_config import load_lab_config
    from services.tools.plan_bench.plan_report import write_plan_report

    runs = Path(args.runs)
    out = Path(args.out) if args.out else runs.parent / "report"
    try:
        figures = write_plan_report(load_lab_config(args.config), runs, Path(args.model) if args.model else None, out)
    except (ValueError, OSError) as exc:
        print_error(console, f"{exc} (run `pushlab bench plan` first?)", "report plans")
        return 2
    for f in figures:
        console.print(f"wrote {f}")
    return 0


COMMANDS = (
    Command(
        "plans",
        "planning trees, executed vs planned paths, reuse and timings",
        _report,
        _report_arguments,
        group="report",
    ),
    Command(
        "plan",
        "push planning and closed-loop execution on the sim's scenarios",
        _bench,
        _bench_arguments,
        group="bench",
    ),
)
