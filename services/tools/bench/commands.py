"""`pushlab bench bus`: the typed bus against raw Zenoh, same run, same payloads (round trip, throughput)."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from services.runtime.commands import Command, number, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of

BUS_LIMITS = (
    Limit("p50_ratio", "typed p50 <= {limit}x raw zenoh's", 1.5),
    Limit("p50_us", "typed p50 <= {limit} us", 500.0),
)


def _run(args: argparse.Namespace, console: Console) -> int:
    from services.tools.bench.bus_bench import run_bus_bench

    goal = goal_of(args, BUS_LIMITS)
    latencies, throughputs = run_bus_bench(
        args.count, args.throughput_count, progress=lambda s: console.print(f"[dim]{s}[/]")
    )
    table = Table(title="bus round trip (ping -> echo process -> pong), microseconds")
    for col in ("mode", "body B", "payload B", "p50 us", "p99 us", "p50 typed/raw"):
        table.add_column(col, justify="right")
    by_size: dict[int, float] = {}
    for res in latencies:
        ratio = ""
        if res.mode == "raw zenoh":
            by_size[res.body_bytes] = res.pct(0.5)
        else:
            r = res.pct(0.5) / by_size[res.body_bytes]
            size = f"{res.body_bytes} B body"
            good = goal.judge("p50_ratio", r, f"{size} {r:.2f}x", size)
            good &= goal.judge("p50_us", res.pct(0.5), f"{size} {res.pct(0.5):.0f} us", size)
            ratio = f"[{'green' if good else 'red'}]{r:.2f}x[/]"
        table.add_row(
            res.mode,
            str(res.body_bytes),
            str(res.payload_bytes),
            f"{res.pct(0.5):.0f}",
            f"{res.pct(0.99):.0f}",
            ratio,
        )
    console.print(table)
    tput = Table(title="echo throughput (100 B body, back-to-back sends)")
    for col in ("mode", "messages", "seconds", "messages/s"):
        tput.add_column(col, justify="right")
    for t in throughputs:
        tput.add_row(t.mode, str(t.messages), f"{t.seconds:.2f}", f"{t.per_s:,.0f}")
    console.print(tput)
    raw_t, typed_t = throughputs
    console.print(f"typed/raw throughput: {typed_t.per_s / raw_t.per_s:.2f}x")
    console.print(goal.line(f"{goal.text()}, every body size"), soft_wrap=True)
    return goal.exit_code


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--count", type=whole_number(), default=2000, help="round trips per payload size")
    p.add_argument("--throughput-count", type=whole_number(), default=20000)
    goal_argument(p, BUS_LIMITS)


FUZZ_LIMITS = (
    Limit("restarts", "at most {limit} crashes or restarts", 0),
    Limit("rtde_mismatches", "at most {limit} RTDE packets not met as a UR controller meets them", 0),
    Limit("arm_state_ratio", "the robot's arm-state stream >= {limit}x its quiet rate under fuzz", 0.8, at_most=False),
)


def _fuzz(args: argparse.Namespace, console: Console) -> int:
    import tempfile
    from pathlib import Path

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from services.tools.bench.fuzz_bench import run_fuzz_bench
    from services.tools.bench.fuzz_report import goal_line, input_table, lab_table, problems

    with (
        tempfile.TemporaryDirectory(prefix="pushlab-fuzz-") as tmp,
        Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
        ) as bars,
    ):
        tasks: dict[str, object] = {}

        def progress(phase: str, done: int, total: int) -> None:
            if phase not in tasks:
                tasks[phase] = bars.add_task(phase, total=total)
            bars.update(tasks[phase], completed=done)  # type: ignore[arg-type]

        figures = run_fuzz_bench(
            Path(args.keep or tmp), args.per_key, args.rtde_packets, args.dashboard_lines, progress
        )
    console.print(lab_table(figures))
    console.print(input_table(figures))
    for line in problems(figures):
        console.print(f"[red]problem:[/] {line}", highlight=False)
    seconds = ", ".join(f"{k} {v:.0f} s" for k, v in figures.seconds.items())
    console.print(f"time: {seconds}")
    goal = goal_of(args, FUZZ_LIMITS)
    console.print(goal_line(figures, goal), soft_wrap=True)
    return goal.exit_code


def _fuzz_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--per-key", type=whole_number(), default=10_000, help="malformed payloads per typed key and queryable"
    )
    p.add_argument(
        "--rtde-packets", type=whole_number(0), default=100_000, help="mutated packets to the sim's RTDE port"
    )
    p.add_argument("--dashboard-lines", type=whole_number(0), default=2_000, help="garbage lines to the dashboard port")
    p.add_argument("--keep", default=None, help="run the lab in this folder and keep its logs")
    goal_argument(p, FUZZ_LIMITS)


def _soak(args: argparse.Namespace, console: Console) -> int:
    import time
    from pathlib import Path

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from lab_config import load_lab_config
    from services.tools.bench.soak_figures import SOAK_LIMITS, goal_line
    from services.tools.bench.soak_report import run_lines, service_table, soak_plot
    from services.tools.bench.soak_run import run_soak

    goal = goal_of(args, SOAK_LIMITS)
    base = load_lab_config(args.config)
    out = Path(args.out) if args.out else Path(base.lab.runs_dir) / time.strftime("soak-%Y%m%d-%H%M%S")
    if (out / "dataset").exists():
        console.print(f"[red]error:[/] {out} holds a soak already: give another --out")
        return 2
    with Progress(
        TextColumn("[bold]soak[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[note]}"),
        TimeElapsedColumn(), console=console,
    ) as bars:  # fmt: skip
        task = bars.add_task("pushes", total=args.pushes, note="")
        figures, session = run_soak(
            base, out, args.pushes, args.sample_period_s, lambda n, note: bars.update(task, completed=n, note=note)
        )
    console.print(service_table(figures))
    for line in run_lines(figures):
        console.print(line, highlight=False)
    if figures.samples:
        console.print(f"figure: {soak_plot(figures, out / 'soak.png')}")
    console.print(f"session: {session}")
    console.print(goal_line(figures, goal), soft_wrap=True, highlight=False)
    return goal.exit_code


def _soak_arguments(p: argparse.ArgumentParser) -> None:
    from lab_config import DEFAULT_CONFIG

    p.add_argument("--pushes", type=whole_number(10, 1_000_000), default=10_000, help="pushes the explorer makes")
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--out", default=None, help="soak folder (default: runs/soak-<date>-<time>)")
    p.add_argument(
        "--sample-period-s",
        type=number(0, 600, above_minimum=True),
        default=5.0,
        help="how often every process is sampled",
    )
    from services.tools.bench.soak_figures import SOAK_LIMITS

    goal_argument(p, SOAK_LIMITS)


COMMANDS = (
    Command("bus", "typed bus vs raw zenoh: round-trip latency and throughput", _run, _arguments, group="bench"),
    Command("fuzz", "a running lab under hostile bus payloads and RTDE packets", _fuzz, _fuzz_arguments, group="bench"),
    Command(
        "soak", "a lab exploring for hours: memory, descriptors, restarts, zones", _soak, _soak_arguments, group="bench"
    ),
)
