"""What `pushlab logs info|cat|replay` do with a session MCAP (the arguments: `commands.py`).

Exit codes: 0 the whole file was read; 1 it was read but something in it was skipped (damage, with byte offsets
on stderr); 2 nothing could be read (no such file, not an MCAP) or the arguments were wrong.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

from rich.console import Console

from lab_config import load_lab_config
from protocols.key_expr import KeyFilter
from protocols.mcap_log import LoggedMessage, ReadReport, read_bus_messages
from services.runtime.commands import print_error
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE
from services.runtime.stop_signals import stop_on_signals
from services.tools.logreview.dump import dump_lines
from services.tools.logreview.replay import replay
from services.tools.logreview.summary import READ_WHOLE, UNREADABLE, print_file_summary, report_problems


def _filtered(path: Path, key_filter: KeyFilter, report: ReadReport) -> Iterator[LoggedMessage]:
    return (m for m in read_bus_messages(path, report) if key_filter.matches(m.key))


def _existing(path: Path, console: Console) -> bool:
    if not path.is_file():
        print_error(console, f"{path}: no such file")
        return False
    return True


def info(args: argparse.Namespace, console: Console) -> int:
    path = Path(args.file)
    if not _existing(path, console):
        return UNREADABLE
    report = print_file_summary(path, console)
    return report_problems(path, report, console)


def cat(args: argparse.Namespace, console: Console) -> int:
    path = Path(args.file)
    errors = Console(stderr=True)
    if not _existing(path, errors):
        return UNREADABLE
    report = ReadReport()
    try:
        for n, line in enumerate(dump_lines(_filtered(path, args.key, report))):
            if args.limit is not None and n >= args.limit:
                break
            sys.stdout.write(line + "\n")
        sys.stdout.flush()
    except BrokenPipeError:  # `pushlab logs cat ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return READ_WHOLE
    return report_problems(path, report, errors)


def replay_log(args: argparse.Namespace, console: Console) -> int:
    path = Path(args.file)
    if not _existing(path, console):
        return UNREADABLE
    report = ReadReport()
    lab = load_lab_config(args.config)
    endpoint = args.connect or lab.bus.hub_endpoint
    stop = threading.Event()
    stop_on_signals(stop)
    with lab_client(lab, "replay", OPERATOR_ROLE, connect=endpoint, lab_id=args.lab_id).open() as bus:
        stop.wait(0.5)  # let the session join the hub before the first message
        sent = replay(
            _filtered(path, args.key, report),
            bus.put_raw,
            rate=args.rate,
            lab_id=args.lab_id,
            should_stop=stop.is_set,
        )
    code = report_problems(path, report, console)
    if code != UNREADABLE:
        console.print(f"replayed {sent} messages from {path.name} onto {endpoint}", highlight=False)
    return code
