"""`pushlab bench push`: pushes through ur_rtde against the sim, first contact vs the commanded approach point."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from services.runtime.commands import Command, print_note, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of

PUSH_LIMITS = (
    Limit("good_ratio", "a share >= {limit} of the pushes answered ok and touching the box", 1.0, at_most=False),
    Limit("approach_max_mm", "every first contact within {limit} mm of its approach point", 2.0),
    Limit("arm_box_contacts", "at most {limit} transit contacts of other arm parts with the box", 0),
)


def _push(args: argparse.Namespace, console: Console) -> int:
    import numpy as np

    from services.robot.push_bench import run_push_bench

    goal = goal_of(args, PUSH_LIMITS)
    r = run_push_bench(args.pushes, progress=lambda s: console.print(f"[dim]{s}[/]"))
    errs = np.array(r.approach_errors_m) * 1000
    table = Table(title=f"{args.pushes} pushes through ur_rtde (sim pusher offset off)")
    for col in ("measure", "value"):
        table.add_column(col)
    table.add_row("pushes answered ok and touching the box", f"{len(r.approach_errors_m)} / {args.pushes}")
    table.add_row("first contact vs approach point, median mm", f"{np.median(errs):.2f}" if errs.size else "-")
    table.add_row("first contact vs approach point, max mm", f"{errs.max():.2f}" if errs.size else "-")
    table.add_row("arm parts other than the pusher near the box", str(r.arm_box_contacts))
    table.add_row("wall seconds per push (rtf 4), median", f"{np.median(r.seconds_per_push):.2f}")
    console.print(table)
    for reason in r.failed:
        print_note(console, reason, "failed")
    good = len(r.approach_errors_m)
    goal.judge("good_ratio", r.good_ratio, f"{good}/{args.pushes} pushes ok and in contact")
    worst = float(errs.max()) if errs.size else None
    goal.judge("approach_max_mm", worst, f"worst first contact {worst:.2f} mm" if worst is not None else "no contact")
    goal.judge("arm_box_contacts", r.arm_box_contacts, f"{r.arm_box_contacts} transit contacts")
    console.print(goal.line(goal.text()), soft_wrap=True)
    return goal.exit_code


def _push_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pushes", type=whole_number(), default=20)
    goal_argument(p, PUSH_LIMITS)


COMMANDS = (
    Command(
        "push",
        "approach-point accuracy of pushes through ur_rtde, transit contacts",
        _push,
        _push_arguments,
        group="bench",
    ),
)
