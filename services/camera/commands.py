"""The camera's commands: `pushlab calibrate` (intrinsics from the sim's chessboard) and `pushlab bench
localize` (localisation accuracy against ground truth, detection rates)."""

from __future__ import annotations

import argparse

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command, whole_number


def _calibrate(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from lab_config import load_lab_config
    from services.camera.calibrate_command import run_calibration

    return run_calibration(load_lab_config(args.config), Path(args.out), args.views, console, args.connect)


def _calibrate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG))
    p.add_argument("--views", type=whole_number(3), default=25)
    p.add_argument("--out", default="runs/calibration/camera.json")
    p.add_argument("--connect", default=None, help="bus endpoint (default: the lab_config hub)")


COMMANDS = (
    Command(
        "calibrate",
        "intrinsic camera calibration with the sim's chessboard (thesis 4.2)",
        _calibrate,
        _calibrate_arguments,
    ),
)
