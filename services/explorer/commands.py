"""The explorer's commands: `pushlab explore` (a dataset by autonomous exploration, one robot or a farm),
`pushlab report explore` (the thesis's figures 5.1-5.3 from a dataset) and `pushlab bench explore`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.table import Table

from services.runtime.commands import Command, print_error


def print_counts(counts: dict[str, int], console: Console) -> None:
    table = Table(title="dataset counts", title_justify="left")
    table.add_column("count")
    table.add_column("value", justify="right")
    for key in sorted(counts):
        table.add_row(key, str(counts[key]))
    console.print(table)


def _report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder")
    p.add_argument("--out", default=None, help="report folder (default: <dataset>/report)")


def _report(args: argparse.Namespace, console: Console) -> int:
    from protocols.push_dataset import DatasetFormatError
    from services.explorer.report import write_explore_report

    try:
        report = write_explore_report(Path(args.dataset), Path(args.out) if args.out else None)
    except DatasetFormatError as exc:
        print_error(console, str(exc), "report explore")
        return 2
    print_counts(report.counts, console)
    console.print(f"coverage of the table: {report.coverage.text()}", soft_wrap=True)
    for f in report.figures:
        console.print(f"wrote {f}")
    return 0


COMMANDS = (
    Command("explore", "figures 5.1-5.3 of the thesis from a push dataset", _report, _report_arguments, group="report"),
)
