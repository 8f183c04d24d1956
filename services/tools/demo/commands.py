"""`pushlab demo`: the README's main job. A lab on the embedded defaults explores, learns, plans and executes
(thesis 3.2-3.5) as cooperating processes, then leaves one folder with the session log, the dataset, the models
and `report.html`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command, print_error, whole_number


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--quick", action="store_true", help="120 pushes and a short training: under three minutes")
    p.add_argument("--pushes", type=whole_number(20, 100_000), default=None, help="pushes to explore (default 1000)")
    p.add_argument("--out", default=None, help="demo folder (default: runs/demo-<date>-<time>)")


def _demo(args: argparse.Namespace, console: Console) -> int:
    from dataclasses import replace

    from lab_config import load_lab_config
    from services.tools.demo.demo_lab import SIZES, DemoPaths
    from services.tools.demo.demo_report import write_demo_report
    from services.tools.demo.demo_run import run_demo
    from services.tools.logreview.summary import print_session_summary

    base = load_lab_config(args.config)
    size = SIZES["quick" if args.quick else "default"]
    if args.pushes:
        size = replace(size, pushes=args.pushes)
    out = Path(args.out) if args.out else Path(base.lab.runs_dir) / time.strftime("demo-%Y%m%d-%H%M%S")
    if (out / "dataset").exists():
        print_error(console, f"{out} holds a demo already: give another --out", "demo")
        return 2
    paths = DemoPaths(out)
    console.print(f"[bold]pushlab demo[/]: {size.pushes} pushes, then analytic / B0 / N2, then multi-step MPC "
                  f"round a wall; everything in {out}")  # fmt: skip
    outcome, session, code = run_demo(base, paths, size, console)
    print_session_summary(session, console)
    summary = write_demo_report(outcome, paths, session, load_lab_config(paths.lab_file))
    for line in summary["lines"]:
        console.print(f"  {line}", highlight=False)
    console.print(f"report: {paths.report}")
    if outcome.error:
        print_error(console, outcome.error, "demo")
        return 1
    return code


COMMANDS = (
    Command(
        "demo", "the whole loop on the embedded defaults: explore, learn, plan, execute; report.html", _demo, _arguments
    ),
)
