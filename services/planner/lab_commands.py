"""`pushlab plan` and `pushlab execute`: ask a running lab's planner over the bus, as any client would. Execute
shows the execution's progress (pushes, plans, distance to the goal) from `planner/execution_progress`."""

from __future__ import annotations

import argparse
import math
import threading
import uuid

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from lab_config import load_lab_config
from protocols import topics
from protocols.bus import Bus, BusError
from protocols.messages import ExecuteRequest, ExecutionProgress, PlanRequest, SE2Pose
from services.runtime.commands import print_error
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE


def parse_pose(text: str) -> SE2Pose:
    """'x,y,yaw' in metres and radians (table frame), each finite, else ArgumentTypeError saying what is wrong."""
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not x,y,yaw (metres, metres, radians)") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} must be three finite numbers x,y,yaw")
    if max(abs(values[0]), abs(values[1])) > 10:
        raise argparse.ArgumentTypeError(f"{text!r}: x and y are metres on the table (within 10 m)")
    return SE2Pose.of(*values)


def _bus(args: argparse.Namespace) -> Bus:
    lab = load_lab_config(args.config)
    endpoint = args.connect or lab.bus.hub_endpoint
    return lab_client(lab, "planner_cli", OPERATOR_ROLE, connect=endpoint, lab_id=args.lab_id or lab.lab.lab_id)


def run_plan(args: argparse.Namespace, console: Console) -> int:
    request = PlanRequest(
        request_id=f"cli-{uuid.uuid4().hex[:8]}", start=args.start, goal=args.goal, strategy=args.strategy,
        planner=args.planner, time_limit_s=args.time_limit_s or 0.0, include_tree=False,
    )  # fmt: skip
    try:
        with _bus(args).open(retry_for_s=5) as bus, console.status("planning"):
            reply = bus.query(topics.PLAN_PUSHES, request, timeout_s=(args.time_limit_s or 60) + 30)
    except BusError as exc:
        print_error(console, f"{exc} (is a lab with the planner enabled running?)", "plan")
        return 1
    if reply.plan is None:
        print_error(console, reply.reason, "plan")
        return 1
    p = reply.plan
    console.print(
        f"{'exact' if p.exact else 'approximate'} plan {p.plan_id} ({p.strategy} on {p.planner}, model {p.model_id}): "
        f"{len(p.pushes)} pushes in {p.planning_time_s:.2f} s"
    )
    for i, (push, pose) in enumerate(zip(p.pushes, p.predicted_poses, strict=True)):
        console.print(
            f"  {i + 1:3d}  border {push.border_param:.3f}  angle {push.push_angle_rad:+.3f} rad  "
            f"d {100 * push.distance_m:.1f} cm  ->  x {pose.x_m:+.3f} y {pose.y_m:+.3f} yaw {pose.yaw_rad:+.3f}"
        )
    return 0 if reply.ok else 1


def run_execute(args: argparse.Namespace, console: Console) -> int:
    request = ExecuteRequest(
        request_id=f"cli-{uuid.uuid4().hex[:8]}", goal=args.goal, executor=args.executor, strategy=args.strategy,
        planner=args.planner, max_pushes_count=args.max_pushes or 0,
    )  # fmt: skip
    limit = args.max_pushes or 150
    try:
        with (
            _bus(args).open(retry_for_s=5) as bus,
            Progress(
                TextColumn("[bold]{task.fields[state]}[/]"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[note]}"), TimeElapsedColumn(), console=console,
            ) as progress,
        ):  # fmt: skip
            task = progress.add_task("pushes", total=limit, state="starting", note="")
            lock = threading.Lock()

            def on_progress(m: ExecutionProgress, key: str) -> None:
                if m.request_id != request.request_id:
                    return
                with lock:
                    d = f"distance {m.distance_to_goal:.3f}" if m.distance_to_goal is not None else ""
                    progress.update(task, completed=m.pushes_count, state=m.state, note=f"{m.plans_count} plans {d}")

            bus.subscribe(topics.EXECUTION_PROGRESS, on_progress)
            reply = bus.query(topics.EXECUTE_PLAN, request, timeout_s=args.timeout_s)
    except BusError as exc:
        print_error(console, f"{exc} (is a lab with the planner enabled running?)", "execute")
        return 1
    d = f"{reply.distance_to_goal:.3f}" if reply.distance_to_goal is not None else "-"
    verdict = "reached the goal" if reply.reached else f"did not reach the goal: {reply.reason}"
    plans = plans_phrase(reply.plans_count, reply.reused_plans_count, reply.fallback_plans_count,
                         reply.model_switches_count)  # fmt: skip
    console.print(
        f"{args.executor}: {verdict}; {reply.pushes_count} pushes, {plans}, SE(2) distance {d}, planning "
        f"{reply.planning_time_s:.1f} s"
    )
    return 0 if reply.reached else 1


def plans_phrase(plans: int, kept: int, fallback: int, switches: int) -> str:
    """How an execution planned, as `pushlab execute` and the demo page say it: "7 plans (1 kept, 2 at the
    fallback confidence), 1 model switches"; the counts that are 0 left out but the kept one."""
    at_fallback = f", {fallback} at the fallback confidence" if fallback else ""
    switched = f", {switches} model switches" if switches else ""
    return f"{plans} plans ({kept} kept{at_fallback}){switched}"
