"""`pushlab explore` (a lab session of one robot or a farm exploring into a dataset) and `pushlab bench
explore` (pushes per hour against the in-process floor)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.explorer.commands import print_counts
from services.runtime.commands import Command, number, print_error, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of

EXPLORE_LIMITS = (
    Limit("pushes_per_hour", "one robot >= {limit} pushes/h", 10_000, at_most=False),
    Limit("floor_ratio", "<= {limit}x the in-process floor", 1.5),
    Limit("farm_speedup", "a farm >= {limit}x one robot", 1.5, at_most=False),
    # issue 26: training while exploring must not slow the lab's pushes by more than 15 %
    Limit("online_rate_ratio", "training online >= {limit}x the push rate without", 0.85, at_most=False),
)

HOSTS_LIMITS = (
    Limit(
        "cpu_ratio",
        "a farm of 2 hosts, a core per cell, <= {limit}x the steady CPU-seconds per push of one robot on one core",
        1.1,
    ),
    Limit("sample_faults", "{limit} duplicate or lost samples", 0),
)


def _explore_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--pushes", type=whole_number(1, 10_000_000), required=True, help="samples the dataset should hold")
    p.add_argument("--out", required=True, help="dataset folder (continued if it exists)")
    p.add_argument("--robots", type=whole_number(1, 32), default=None, help="default: [farm] robots_count")
    p.add_argument("--protocol", type=whole_number(1, 4), default=None, help="thesis table 3.1; default: config")
    p.add_argument(
        "--real-time-factor",
        type=number(0, 1000),
        default=0.0,
        help="sim speed: 0 = as fast as the machine allows (default), 1 = real time",
    )
    p.add_argument("--seed", type=whole_number(0, 2**31), default=1)


def _explore(args: argparse.Namespace, console: Console) -> int:
    from protocols.push_dataset import DatasetFormatError
    from services.tools.exploration.exploration_run import plan_robot_labs, run_exploration
    from services.tools.exploration.farm import export_host_joins

    lab = load_lab_config(args.config)
    robots = args.robots or lab.farm.robots_count
    dataset = Path(args.out)
    work = Path(lab.lab.runs_dir) / f"explore-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        labs, have = plan_robot_labs(
            lab,
            dataset,
            args.pushes,
            robots,
            work,
            protocol=args.protocol,
            real_time_factor=args.real_time_factor,
            seed=args.seed,
        )
    except (ValueError, DatasetFormatError) as exc:
        print_error(console, str(exc), "explore")
        return 2
    if have >= args.pushes:
        console.print(f"{dataset} already holds {have} samples (asked for {args.pushes}): nothing to do")
        return 0
    console.print(
        f"exploring into {dataset} ({have} samples so far) with {robots} robot(s): "
        + ", ".join(f"{r.robot_id} at {r.lab.services['robot'].arm_host}" for r in labs)  # type: ignore[attr-defined]
        + f"; lab files in {work}"
    )
    for join in export_host_joins(labs):
        console.print(f"robot {join.robot_id}'s cell is host {join.host}: there, run `{join.command()}`")
    outcome = run_exploration(labs, dataset, args.pushes, console)
    print_counts(outcome.counts, console)
    console.print(
        f"{outcome.samples}/{outcome.wanted} samples; {outcome.pushes_per_hour:,.0f} pushes per hour after start-up; "
        f"sessions: {', '.join(str(s) for s in outcome.sessions)}"
    )
    return 0 if outcome.samples >= outcome.wanted else 1


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--pushes", type=whole_number(10, 100_000), default=150, help="one robot's pushes")
    p.add_argument("--farm-pushes", type=whole_number(10, 100_000), default=200, help="the farm's pushes")
    p.add_argument("--floor-pushes", type=whole_number(5, 100_000), default=60, help="in-process pushes")
    p.add_argument("--robots", type=whole_number(1, 8), default=2, help="farm size (1: no farm run)")
    p.add_argument(
        "--online-pushes", type=whole_number(0, 100_000), default=0,
        help="also one robot with the learner training online vs without, this many pushes each (0: not run)",
    )  # fmt: skip
    goal_argument(p, EXPLORE_LIMITS)


def _bench(args: argparse.Namespace, console: Console) -> int:
    from services.tools.exploration import explore_bench as eb

    result = eb.run_explore_bench(
        args.pushes, args.farm_pushes, args.floor_pushes, args.robots, console,
        progress=lambda s: console.print(f"[dim]{s}[/]"), config=Path(args.config), online_pushes=args.online_pushes,
    )  # fmt: skip
    table = Table(title="exploration: pushes per wall-clock hour (start-up excluded), this machine")
    for col in ("mode", "pushes", "pushes/h", "s/push"):
        table.add_column(col, justify="right")
    rows = [("in-process floor (no bus, RTDE or processes)", len(result.floor.seconds_per_sample),
             result.floor.pushes_per_hour)]  # fmt: skip
    rows.append(("full pipeline, 1 robot (all processes, MCAP)", result.one.samples, result.one.pushes_per_hour))
    if result.farm is not None:
        rows.append((f"full pipeline, farm of {result.robots}", result.farm.samples, result.farm.pushes_per_hour))
    if result.online is not None:
        o = result.online
        rows.append(("1 robot, no learner (same seed)", o.without.samples, o.without.pushes_per_hour))
        rows.append(("1 robot, learner training online", o.with_learning.samples, o.with_learning.pushes_per_hour))
    for name, n, rate in rows:
        table.add_row(name, str(n), f"{rate:,.0f}", f"{3600 / rate:.3f}" if rate else "-")
    console.print(table)
    console.print(
        f"pipeline / floor: {result.floor_ratio:.2f}x slower; "
        + (f"farm / one robot: {result.farm_speedup:.2f}x; " if result.farm is not None else "")
        + f"MCAP recorded: {result.recorded_bytes / 1e6:.0f} MB; floor interventions {result.floor.interventions}; "
        f"thesis: about 450 pushes per hour on the real robot"
    )
    if result.online is not None:
        o = result.online
        console.print(
            f"online training: {len(o.versions)} versions ({sum(v.accepted for v in o.versions)} kept) in "
            f"{o.training_s:.0f} s of training, the trainer at work {100 * o.busy_fraction:.0f} % of the exploration; "
            f"push rate {o.ratio:.2f}x without"
        )
    goal = goal_of(args, EXPLORE_LIMITS)
    result.judge(goal)
    title = "; ".join(goal.words(k) for k in result.judged)
    console.print(goal.line(title), soft_wrap=True)
    return goal.exit_code


def _hosts_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--pushes", type=whole_number(10, 100_000), default=120, help="one robot's pushes")
    p.add_argument("--farm-pushes", type=whole_number(10, 100_000), default=120, help="each farm's pushes")
    p.add_argument("--sizes", default="2,3", help="farm sizes sharing the cores, comma-separated, or none")
    p.add_argument(
        "--repeats", type=whole_number(1, 20), default=5, help="pairs one core / farm of 2, in ABBA order; the median"
    )
    p.add_argument(
        "--transport", choices=("tls", "tcp"), default="tls", help="the hosts' link to the hub (tcp: what TLS costs)"
    )
    goal_argument(p, HOSTS_LIMITS)


def _hosts(args: argparse.Namespace, console: Console) -> int:
    from services.tools.exploration import hosts_bench as hb

    try:
        sizes = () if args.sizes == "none" else tuple(int(v) for v in args.sizes.split(","))
        if any(not 1 <= n <= 8 for n in sizes):
            raise ValueError
    except ValueError:
        print_error(console, f"--sizes {args.sizes!r}: comma-separated host counts 1-8", "bench hosts")
        return 2
    try:
        result = hb.run_hosts_bench(args.pushes, args.farm_pushes, sizes, args.repeats,
                                    lambda t: console.print(f"[dim]{t}[/]"), Path(args.config),
                                    args.transport)  # fmt: skip
    except RuntimeError as exc:
        print_error(console, str(exc), "bench hosts")
        return 1
    table = Table(title=f"exploration across hosts: CPU-seconds per push ({result.cores} cores here, all runs)")
    cols = ("run", "pushes", "wall s", "pushes/h", "CPU-s/push all", "steady", "steady by machine", "hub us/msg",
            "msgs/push")  # fmt: skip
    for col in cols:
        table.add_column(col, justify="right")
    for p in result.phases:
        machines = ", ".join(f"{m} {v:.3f}" for m, v in p.steady_cpu_per_push_s.items())
        table.add_row(
            p.name, str(p.pushes), f"{p.wall_s:.0f}", f"{p.rate_per_hour:,.0f}", f"{p.cpu_per_push_s:.3f}",
            f"{p.steady_per_push_s:.3f}", machines, f"{p.hub_cpu_per_message_s * 1e6:.0f}",
            f"{p.messages / p.pushes:.0f}" if p.pushes else "-",
        )  # fmt: skip
    console.print(table)
    for farm in result.farms:
        shared = result.farm_ratio(farm.robots)
        console.print(
            f"{farm.name}: steady CPU per push {shared:.2f}x one robot's with the whole machine (each robot at "
            f"{farm.rate_per_hour / farm.robots:,.0f}/h against {result.robot_rate_per_hour:,.0f}/h alone)"
            if shared
            else f"{farm.name}: no steady part measured"
        )
    projected = Table(title="projected: N robot machines and one hub machine, each like this one")
    for col in ("machines", "pushes/h", "limited by"):
        projected.add_column(col, justify="right")
    for n in (1, 2, 3, 5, 10, 20):
        rate, hub = result.projection(n)
        robots_rate = n * result.robot_rate_per_hour
        projected.add_row(str(n), f"{rate:,.0f}", "the robots" if rate >= robots_rate - 1 else hub)
    console.print(projected)
    ten, hub = result.projection(10)
    alone = f"{result.robot_rate_per_hour:,.0f}/h" + ("" if result.one else ", on one core")
    console.print(
        f"10 machines: {ten:,.0f} pushes/h. Assumes: each robot machine runs one robot at the rate one robot reached "
        f"alone here ({alone}: its pipeline's latency, not this machine's cores, is the limit); the hub machine "
        f"({result.cores} cores) carries every robot's launcher, hub, recorder and explorer at the CPU per push the "
        f"2-host farm measured on ops, growing linearly ({hub}); the network is not the limit (a push's messages "
        "are a few hundred kB, frames included)"
    )
    goal = goal_of(args, HOSTS_LIMITS)
    result.judge(goal)
    console.print(goal.line(goal.text()), soft_wrap=True)
    return goal.exit_code


COMMANDS = (
    Command(
        "explore", "autonomous push exploration into a dataset (one robot or a farm)", _explore, _explore_arguments
    ),
    Command(
        "hosts",
        "exploration with each robot's cell on a host of its own (network namespaces): CPU per push, projection",
        _hosts,
        _hosts_arguments,
        group="bench",
    ),
    Command(
        "explore",
        "exploration pushes per hour: full pipeline vs in-process floor, one robot and a farm",
        _bench,
        _bench_arguments,
        group="bench",
    ),
)
