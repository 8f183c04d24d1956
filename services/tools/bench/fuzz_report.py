"""The tables and the goal line `pushlab bench fuzz` prints from its FuzzFigures."""

from __future__ import annotations

from rich.table import Table

from services.runtime.goal_line import Goal
from services.tools.bench.fuzz_bench import SERVICES, FuzzFigures


def _yes(ok: bool) -> str:
    return "[green]yes[/]" if ok else "[red]NO[/]"


def lab_table(f: FuzzFigures) -> Table:
    table = Table(title="the lab: quiet baseline vs under fuzz (same run)")
    for col in ("", "baseline (quiet)", "under fuzz"):
        table.add_column(col, justify="right")
    table.add_row("seconds", f"{f.baseline.seconds:.1f}", f"{f.during.seconds:.1f}")
    table.add_row("arm_state rate Hz", f"{f.baseline.arm_state_hz:.1f}", f"{f.during.arm_state_hz:.1f}")
    table.add_row(
        "longest heartbeat gap s", f"{f.baseline.max_heartbeat_gap_s:.2f}", f"{f.during.max_heartbeat_gap_s:.2f}"
    )
    table.add_row("push wall time s (before / after)", f"{f.push_before_s:.2f}", f"{f.push_after_s:.2f}")
    for service in SERVICES:
        table.add_row(
            f"{service}: pid kept, restarts",
            "",
            f"{_yes(f.pids_before.get(service) == f.pids_after.get(service))}, {f.restarts.get(service, '?')}",
        )
    table.add_row("robot arm_lost events", "", str(f.arm_lost_events))
    table.add_row("push after the fuzz", "", f.push_after if f.push_after == "ok" else f"[red]{f.push_after}[/]")
    return table


def input_table(f: FuzzFigures) -> Table:
    table = Table(title="hostile input: sent and what the lab counted")
    for col in ("what", "sent", "counted", "all counted"):
        table.add_column(col, justify="right")
    malformed = sum(f.malformed_sent.values())
    logged = sum(f.logged_rejected.values())
    table.add_row(
        f"malformed payloads on {len(f.stream_keys)} stream keys",
        f"{malformed:,}",
        f"{logged:,} kept as rejected in the MCAP",
        _yes(f.logged_rejected == f.malformed_sent),
    )
    table.add_row(
        "valid events among them",
        f"{f.valid_sent:,}",
        f"{f.logged_valid:,} in the MCAP",
        _yes(f.logged_valid == f.valid_sent),
    )
    sent, refused = sum(f.queries_sent.values()), sum(f.queries_refused.values())
    table.add_row(
        f"malformed requests to {len(f.queries_sent)} queryables",
        f"{sent:,}",
        f"{refused:,} answered 'bad request'",
        _yes(f.queries_refused == f.queries_sent),
    )
    wrong = sum(f.rtde_mismatches.values())
    table.add_row(
        "mutated RTDE packets (30004)",
        f"{f.rtde_packets:,}",
        f"{f.rtde_packets - wrong:,} met as a UR controller meets them ({f.rtde_closed_by_sim:,} of "
        f"{f.rtde_connections:,} connections closed by the sim)",
        _yes(wrong == 0),
    )
    table.add_row(
        "garbage dashboard lines (29999)",
        f"{f.dashboard_lines:,}",
        f"{f.dashboard_lines - f.dashboard_mismatches:,} answered 'could not understand'",
        _yes(f.dashboard_mismatches == 0),
    )
    reported = ", ".join(f"{s} {n:,}" for s, n in sorted(f.rejected_reported.items()) if n)
    table.add_row("refusals the services report (heartbeats)", "", reported or "none", "")
    return table


def problems(f: FuzzFigures) -> list[str]:
    found = list(f.log_damage) + f.queries_other[:5] + f.rtde_examples[:10]
    found += [
        f"{k}: {f.malformed_sent[k]} sent, {f.logged_rejected[k]} logged"
        for k in f.malformed_sent
        if f.logged_rejected[k] != f.malformed_sent[k]
    ][:5]
    return found


def goal_line(f: FuzzFigures, goal: Goal) -> str:
    f.judge(goal)
    title = (
        f"{goal.text()}; every malformed payload kept as rejected and every request refused; every dashboard line "
        "answered; no log damage; the arm kept and a push after the fuzz ok"
    )
    return goal.line(title)
