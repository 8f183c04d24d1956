"""`pushlab bench ...`: benchmarks that print their figures next to a baseline measured in the same run."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

P50_RATIO_GOAL = 1.5
P50_ABS_GOAL_US = 500.0


def run_bench(args: argparse.Namespace, console: Console) -> int:
    if args.bench_command == "bus":
        return _bench_bus(args, console)
    if args.bench_command == "sim":
        return _bench_sim(args, console)
    raise AssertionError(args.bench_command)


def _bench_bus(args: argparse.Namespace, console: Console) -> int:
    from services.bench.bus_bench import run_bus_bench

    latencies, throughputs = run_bus_bench(
        args.count, args.throughput_count, progress=lambda s: console.print(f"[dim]{s}[/]")
    )
    table = Table(title="bus round trip (ping -> echo process -> pong), microseconds")
    for col in ("mode", "body B", "payload B", "p50 us", "p99 us", "p50 typed/raw"):
        table.add_column(col, justify="right")
    verdicts: list[str] = []
    by_size: dict[int, float] = {}
    for res in latencies:
        ratio = ""
        if res.mode == "raw zenoh":
            by_size[res.body_bytes] = res.pct(0.5)
        else:
            r = res.pct(0.5) / by_size[res.body_bytes]
            good = r <= P50_RATIO_GOAL and res.pct(0.5) <= P50_ABS_GOAL_US
            verdicts.append(f"{res.body_bytes} B body: {'met' if good else 'NOT met'}")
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
    goal = f"goal p50 <= {P50_RATIO_GOAL}x raw and <= {P50_ABS_GOAL_US:.0f} us: "
    console.print(goal + "; ".join(verdicts))
    return 0


SIM_RATIO_GOAL = 1.5


def _bench_sim(args: argparse.Namespace, console: Console) -> int:
    from services.bench.sim_bench import in_process_cycles, rtde_cycles

    console.print(f"[dim]in-process push cycles: {args.repeats}[/]")
    local = in_process_cycles(args.repeats)
    console.print(f"[dim]ur_rtde push cycles: {args.repeats}[/]")
    remote = rtde_cycles(args.repeats)
    table = Table(title="one push cycle: transit, push 3 cm, retreat, 3 frames (wall seconds)")
    for col in ("mode", "runs", "median s", "min s", "max s"):
        table.add_column(col, justify="right")
    for t in (local, remote):
        table.add_row(
            t.mode, str(len(t.seconds)), f"{t.median_s:.3f}", f"{min(t.seconds):.3f}", f"{max(t.seconds):.3f}"
        )
    console.print(table)
    ratio = remote.median_s / local.median_s
    verdict = "met" if ratio <= SIM_RATIO_GOAL else "NOT met"
    console.print(f"ur_rtde / in-process: {ratio:.2f}x (goal <= {SIM_RATIO_GOAL}x: {verdict})")
    return 0
