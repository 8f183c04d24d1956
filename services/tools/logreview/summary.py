"""What a session log holds (per key counts, rates and time span, from LoggedMessage) and how `pushlab logs`
prints it: the table, and what it says about a damaged file (its exit codes)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from protocols import codec
from protocols.mcap_log import LoggedMessage, ReadReport, read_bus_messages
from protocols.messages import TransitReport
from protocols.topics import TRANSIT, stream_for_key
from services.runtime.commands import print_error, print_note


@dataclass
class KeyStats:
    key: str
    role: str
    kind: str  # the schema the file gives it, else its role (raw, rejected, foreign encoding)
    count: int = 0
    bytes_total: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass
class LogSummary:
    keys: dict[str, KeyStats] = field(default_factory=dict)
    first_ns: int | None = None
    last_ns: int | None = None
    #: the recorder's last word on what never arrived and the host clocks it corrected by
    transit: TransitReport | None = None

    @property
    def message_count(self) -> int:
        return sum(k.count for k in self.keys.values())

    @property
    def duration_s(self) -> float:
        return 0.0 if self.first_ns is None or self.last_ns is None else (self.last_ns - self.first_ns) / 1e9

    def add(self, msg: LoggedMessage) -> None:
        ident = msg.key if msg.role != "rejected" else f"{msg.key} (rejected)"
        stats = self.keys.get(ident)
        if stats is None:
            stats = self.keys[ident] = KeyStats(ident, msg.role, _kind(msg), first_ns=msg.log_time_ns)
        stats.count += 1
        stats.bytes_total += len(msg.payload)
        if msg.role == "message" and msg.key.endswith(_TRANSIT_END) and stream_for_key(msg.key) is TRANSIT:
            with contextlib.suppress(codec.CodecError):
                self.transit = codec.decode(TransitReport, msg.payload)
        stats.last_ns = msg.log_time_ns
        self.first_ns = msg.log_time_ns if self.first_ns is None else min(self.first_ns, msg.log_time_ns)
        self.last_ns = msg.log_time_ns if self.last_ns is None else max(self.last_ns, msg.log_time_ns)


_TRANSIT_END = f"/{TRANSIT.service}/{TRANSIT.name}"


def _kind(msg: LoggedMessage) -> str:
    if msg.role in ("message", "frame_image", "foreign", "foxglove") and msg.schema_name:
        return msg.schema_name
    if msg.role == "foreign":
        return f"foreign ({msg.encoding or 'no encoding'})"
    return msg.role


def summarise(messages: Iterable[LoggedMessage]) -> LogSummary:
    summary = LogSummary()
    for msg in messages:
        summary.add(msg)
    return summary


def summarise_file(path: str | Path) -> tuple[LogSummary, ReadReport]:
    report = ReadReport()
    return summarise(read_bus_messages(path, report)), report


def summary_table(title: str, summary: LogSummary) -> Table:
    table = Table(title=title)
    for col, justify in (
        ("key", "left"),
        ("type", "left"),
        ("count", "right"),
        ("rate Hz", "right"),
        ("bytes", "right"),
    ):
        table.add_column(col, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for stats in sorted(summary.keys.values(), key=lambda s: s.key):
        table.add_row(
            escape(stats.key), escape(stats.kind), str(stats.count), f"{stats.rate_hz:.1f}", f"{stats.bytes_total:,}"
        )
    return table


def print_file_summary(path: Path, console: Console) -> ReadReport:
    """The table of what the file holds (what it says about damage: `review.report_problems`)."""
    summary, report = summarise_file(path)
    if not report.not_mcap:
        title = f"{path.name}: {summary.message_count} messages over {summary.duration_s:.1f} s"
        console.print(summary_table(escape(title), summary))
        if summary.transit is not None:
            console.print(transit_table(summary.transit))
    return report


def transit_table(report: TransitReport) -> Table:
    """The hosts whose clocks the log corrected by, and what never reached the recorder (the recorder's last
    TransitReport in the file)."""
    table = Table(
        title=f"across hosts: {report.lost_count} message(s) lost in transit of {report.received_count:,} received"
        + (f", {report.out_of_order_count} out of order" if report.out_of_order_count else "")
    )
    for col, justify in (("host or key", "left"), ("clock offset ms", "right"), ("+/- ms", "right"), ("lost", "right")):
        table.add_column(col, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for h in report.hosts:
        table.add_row(escape(h.host), f"{h.offset_ns / 1e6:+.3f}", f"{h.error_bound_ns / 1e6:.3f}", "")
    for k in report.keys:
        table.add_row(escape(k.key), "", "", str(k.lost_count))
    return table


#: exit codes of `pushlab logs`: the whole file read, read with something skipped, nothing readable
READ_WHOLE, READ_WITH_SKIPS, UNREADABLE = 0, 1, 2


def report_problems(path: Path, report: ReadReport, console: Console) -> int:
    """Say what the read could not do; the exit code for it."""
    if report.not_mcap:
        print_error(console, f"{path}: {report.not_mcap}")
        return UNREADABLE
    for line in report.problems():
        print_note(console, f"{path.name}: {line}", label="damaged")
    if report.ends_early:
        read = "" if report.damaged else "; every chunk in it was read"
        print_note(
            console,
            f"{path.name} ends without its footer (the recorder did not finish it: killed, or still writing){read}",
        )
    return READ_WITH_SKIPS if report.damaged else READ_WHOLE


def print_session_summary(directory: Path, console: Console) -> None:
    files = sorted(directory.glob("*.mcap"))
    if not files:
        print_note(console, f"no MCAP files in {directory}")
    for path in files:
        report_problems(path, print_file_summary(path, console), console)
