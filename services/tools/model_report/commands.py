"""`pushlab report models`: model errors, learning curves, feature maps and the noise floor, judged on validation;
models with uncertainty, the box's pose as input, and transfer to another object."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from lab_config import load_lab_config
from services.learner.commands import common_arguments, learner_config
from services.runtime.commands import Command, whole_number
from services.runtime.goal_line import goal_argument, goal_of


def _report_arguments(p: argparse.ArgumentParser) -> None:
    common_arguments(p)
    p.add_argument("--runs", type=whole_number(1, 1000), default=20, help="training runs per model (thesis 5.2.2)")
    p.add_argument("--out", default=None, help="report folder (default: <first dataset>/report/models)")
    p.add_argument("--quick", action="store_true", help="a short training protocol (a look, not the figures)")
    p.add_argument("--study", default=None, help="a search study whose winner joins the comparison")
    p.add_argument("--storage", default=None, help="the study's Optuna storage URL (default: search.storage)")
    p.add_argument("--workers", type=whole_number(1, 256), default=None, help="training processes (default: 2)")
    p.add_argument("--floor-repeats", type=whole_number(0, 1000), default=30, help="sim repeats for the noise floor")
    p.add_argument(
        "--transfer", default=None, help="another object's dataset (B or C): adapt this object's model to it"
    )
    p.add_argument("--transfer-runs", type=whole_number(1, 100), default=5, help="draws of its pushes per size")
    p.add_argument("--transfer-test-pushes", type=whole_number(1, 1_000_000), default=500, help="its held-out test set")
    from services.tools.model_report.report_goals import REPORT_LIMITS

    goal_argument(p, REPORT_LIMITS)


def _report(args: argparse.Namespace, console: Console) -> int:
    from services.tools.model_report.model_report import TransferRequest, write_model_report
    from services.tools.model_report.report_goals import REPORT_LIMITS

    cfg = learner_config(args.config)
    if args.storage:
        cfg = cfg.model_copy(update={"search": cfg.search.model_copy(update={"storage": args.storage})})
    out = Path(args.out) if args.out else Path(args.datasets[0]) / "report" / "models"
    transfer = (
        TransferRequest(Path(args.transfer), args.transfer_runs, args.transfer_test_pushes) if args.transfer else None
    )
    return write_model_report(
        [Path(d) for d in args.datasets], cfg, args.runs, out, args.quick, args.study, args.floor_repeats,
        load_lab_config(args.config), console, goal_of(args, REPORT_LIMITS), args.workers or cfg.search.workers_count,
        transfer,
    )  # fmt: skip


COMMANDS = (
    Command(
        "models",
        "model errors, learning curves, feature maps and the noise floor",
        _report,
        _report_arguments,
        group="report",
    ),
)
