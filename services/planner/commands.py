"""The planner's commands: `pushlab bench plan`, `pushlab report plans`, and `pushlab plan` / `pushlab execute`
for a running lab (they ask the planner node over the bus)."""

from __future__ import annotations

import argparse

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command, number, whole_number


def _lab(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="the running lab's lab_config (default: embedded)")
    p.add_argument("--connect", default=None, help="bus endpoint (default: the lab_config hub)")
    p.add_argument("--lab-id", default=None)
    p.add_argument("--strategy", choices=("random", "directed", "steered", "chained"), default="chained")
    p.add_argument("--planner", choices=("RRT", "KPIECE1", "SST"), default="RRT")


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    from services.planner.lab_commands import parse_pose

    _lab(p)
    p.add_argument("--start", type=parse_pose, required=True, help="x,y,yaw (m, m, rad; table frame)")
    p.add_argument("--goal", type=parse_pose, required=True, help="x,y,yaw")
    p.add_argument("--time-limit-s", type=number(0, 600, above_minimum=True), default=None)


def _execute_arguments(p: argparse.ArgumentParser) -> None:
    from services.planner.lab_commands import parse_pose

    _lab(p)
    p.add_argument("--goal", type=parse_pose, required=True, help="x,y,yaw (m, m, rad; table frame)")
    p.add_argument("--executor", choices=("greedy", "mpc", "multi_step", "open_loop"), default="multi_step")
    p.add_argument("--max-pushes", type=whole_number(1, 10_000), default=None)
    p.add_argument("--timeout-s", type=number(0, 86400, above_minimum=True), default=1800.0)


def _plan(args: argparse.Namespace, console: Console) -> int:
    from services.planner.lab_commands import run_plan

    return run_plan(args, console)


def _execute(args: argparse.Namespace, console: Console) -> int:
    from services.planner.lab_commands import run_execute

    return run_execute(args, console)


COMMANDS = (
    Command("plan", "plan pushes start -> goal with a running lab's planner", _plan, _plan_arguments),
    Command(
        "execute", "push the box to a goal, closed loop, with a running lab's planner", _execute, _execute_arguments
    ),
)
