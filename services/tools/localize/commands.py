"""`pushlab bench localize`: the camera's tag localisation in the rendered cell against the sim's true pose,
and its detection rate."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from services.runtime.commands import Command, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of

LOCALIZE_LIMITS = (
    Limit("median_mm", "median position error <= {limit} mm", 1.0),
    Limit("p95_mm", "p95 <= {limit} mm", 3.0),
    Limit("yaw_rad", "median yaw error <= {limit} rad (a pose that never settles: a failure)", 0.01),
    Limit("rate_hz", "pupil detection >= {limit} Hz", 30.0, at_most=False),
)


def _localize(args: argparse.Namespace, console: Console) -> int:
    from services.tools.localize.localize_bench import run_localize_bench

    goal = goal_of(args, LOCALIZE_LIMITS)
    modes, rates, calib = run_localize_bench(
        args.poses, args.frames_per_pose, progress=lambda s: console.print(f"[dim]{s}[/]")
    )
    console.print(
        f"calibration: fx {calib['fx_px']:.1f} fy {calib['fy_px']:.1f} cx {calib['cx_px']:.1f} "
        f"cy {calib['cy_px']:.1f} from {calib['views']} views, RMS {calib['rms_px']:.3f} px "
        "(true lens: 600, 600, 324, 237)"
    )
    table = Table(title=f"box position / yaw error vs ground truth, {args.poses} random poses (default errors)")
    for col in ("pipeline", "settled", "median mm", "p95 mm", "median yaw rad"):
        table.add_column(col, justify="right")
    table.caption = "over every pose tried: one that never settled counts as an error larger than any (inf)"
    for m in modes:
        table.add_row(
            m.name,
            f"{len(m.position_errors_m)}/{len(m.position_errors_m) + m.unsettled}",
            f"{m.stat(m.position_errors_m, 50) * 1000:.2f}",
            f"{m.stat(m.position_errors_m, 95) * 1000:.2f}",
            f"{m.stat(m.yaw_errors_rad, 50):.4f}",
        )
    console.print(table)
    rate_table = Table(title="detection on rendered 640x480 frames, one thread")
    for col in ("detector", "frames/s", "tags found per frame"):
        rate_table.add_column(col, justify="right")
    for r in rates:
        rate_table.add_row(r.name, f"{r.frames_per_s:.1f}", f"{r.tags_found_mean:.2f}")
    console.print(rate_table)
    from pathlib import Path

    from services.runtime.plots import error_cdf_plot

    figure = error_cdf_plot(
        {m.name.split(",")[0]: m.errors_with_failures() for m in modes},
        1000.0,
        "mm",
        "box position error vs ground truth",
        Path(args.plot),
    )
    console.print(f"figure: {figure}")
    console.print(f"poses without a settled estimate: {modes[-1].unsettled} of {args.poses}")
    for err, (x, y, yaw) in modes[-1].worst():
        console.print(f"  worst: {err * 1000:.2f} mm at box x {x:.3f} y {y:.3f} m, yaw {yaw:.2f} rad")
    best = modes[-1]
    median_mm, p95_mm = (best.stat(best.position_errors_m, q) * 1000 for q in (50, 95))
    yaw = best.stat(best.yaw_errors_rad, 50)
    goal.judge("median_mm", median_mm, f"median {median_mm:.2f} mm")
    goal.judge("p95_mm", p95_mm, f"p95 {p95_mm:.2f} mm ({best.unsettled} of {args.poses} poses unsettled)")
    goal.judge("yaw_rad", yaw, f"yaw {yaw:.4f} rad")
    pupil = next(r for r in rates if r.name == "pupil")
    goal.judge("rate_hz", pupil.frames_per_s, f"pupil {pupil.frames_per_s:.0f} Hz")
    console.print(goal.line(goal.text()), soft_wrap=True)
    return goal.exit_code


def _localize_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--poses", type=whole_number(), default=60)
    p.add_argument("--frames-per-pose", type=whole_number(), default=3)
    p.add_argument("--plot", default="runs/bench/localize_errors.png", help="where the error figure goes")
    goal_argument(p, LOCALIZE_LIMITS)


COMMANDS = (
    Command(
        "localize",
        "tag localisation accuracy vs ground truth and detection rate",
        _localize,
        _localize_arguments,
        group="bench",
    ),
)
