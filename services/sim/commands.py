"""The sim's benchmarks: `pushlab bench sim` (a push cycle through ur_rtde vs the same cycle in-process) and
`pushlab bench fidelity` (pushing against the quasi-static reference over the box yaw; the noise spread)."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from services.runtime.commands import Command, number, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of
from services.sim.table_materials import TABLE_MATERIALS

SIM_LIMITS = (Limit("ratio", "ur_rtde / in-process median cycle <= {limit}x", 1.5),)
FIDELITY_LIMITS = (
    Limit("yaw_spread_ratio", "rotation within {limit} of its mean (or 0.1 deg) over the yaw sweep", 0.02),
    Limit("reference_ratio", "mean rotation and translation within {limit} of the reference", 0.10),
    Limit(
        "paper_ratio",
        "Yu 2016 repeat spread (translation, rotation: % of the mean) within 1/{limit}-{limit}x of Table IV's row",
        1.5,
    ),
)


def _sim(args: argparse.Namespace, console: Console) -> int:
    import numpy as np

    from services.sim.rtde_bench import interleaved_cycles

    goal = goal_of(args, SIM_LIMITS)
    console.print(f"[dim]{args.repeats} push cycles each way, interleaved, after one warm-up cycle each[/]")
    result = interleaved_cycles(args.repeats, progress=lambda s: console.print(f"[dim]{s}[/]"))
    table = Table(title="one push cycle: transit, push 3 cm, retreat, 3 frames (wall seconds)")
    for col in ("mode", "runs", "median s", "min s", "max s"):
        table.add_column(col, justify="right")
    for t in (result.local, result.remote):
        table.add_row(
            t.mode, str(len(t.seconds)), f"{t.median_s:.3f}", f"{min(t.seconds):.3f}", f"{max(t.seconds):.3f}"
        )
    console.print(table)
    pairs = result.pair_ratios()
    spread = (
        f"pairs {min(pairs):.2f}-{max(pairs):.2f}x, IQR {np.percentile(pairs, 25):.2f}-{np.percentile(pairs, 75):.2f}x"
    )
    console.print(f"ur_rtde / in-process: {result.ratio:.2f}x (medians; {spread})")
    goal.judge("ratio", result.ratio, f"{result.ratio:.2f}x ({spread})")
    console.print(goal.line(goal.text()), soft_wrap=True)
    return goal.exit_code


def _sim_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=whole_number(), default=30, help="cycles of each mode, interleaved")
    goal_argument(p, SIM_LIMITS)


def _fidelity(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from services.sim.fidelity_bench import PaperProtocol, run_fidelity_bench

    models = [m.strip() for m in args.models.split(",") if m.strip()]
    goal = goal_of(args, FIDELITY_LIMITS)
    protocol = PaperProtocol(args.paper_repeats, args.material, args.wear)
    return run_fidelity_bench(args.yaw_step_deg, args.repeats, models, Path(args.plot), console, goal, protocol)


def _fidelity_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--yaw-step-deg", type=number(0, 180, above_minimum=True), default=5.0)
    p.add_argument("--repeats", type=whole_number(2), default=20, help="repeats of one push with the process noise on")
    p.add_argument("--models", default="corners,uniform", help="support models to sweep (comma separated)")
    p.add_argument("--plot", default="runs/bench/fidelity_yaw_sweep.png", help="where the figure goes")
    p.add_argument(
        "--paper-repeats", type=whole_number(2), default=40, help="repeats of Yu 2016's protocol (the paper: 2,000)"
    )
    p.add_argument("--material", choices=sorted(TABLE_MATERIALS), default="abs", help="the table's Yu 2016 surface")
    p.add_argument("--wear", action="store_true", help="the table's friction wears as the box slides (Yu 2016 V-2)")
    goal_argument(p, FIDELITY_LIMITS)


COMMANDS = (
    Command("sim", "a push cycle through ur_rtde vs the same cycle in-process", _sim, _sim_arguments, group="bench"),
    Command(
        "fidelity",
        "sim pushing vs the quasi-static reference over the box yaw; the noise spread",
        _fidelity,
        _fidelity_arguments,
        group="bench",
    ),
)
