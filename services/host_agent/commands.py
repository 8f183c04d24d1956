"""`pushlab host join`: run the services a lab file places on this machine, as part of the launcher's session."""

from __future__ import annotations

import argparse

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command


def _join_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="the lab file: a copy of the launcher's")
    p.add_argument("--host", required=True, help="this machine's [hosts.<name>] in the lab file")
    p.add_argument(
        "--credentials",
        default=None,
        help="the host's credential bundle (`pushlab keys --export host:NAME FILE` on the launcher's machine); "
        "without it, this machine's own secrets folder (the same machine or a shared disk)",
    )


def _join(args: argparse.Namespace, console: Console) -> int:
    import threading
    from pathlib import Path

    from lab_config import load_lab_config
    from services.host_agent.agent_run import run_agent
    from services.runtime.commands import print_error
    from services.runtime.stop_signals import stop_on_signals

    lab = load_lab_config(args.config)
    if args.host not in lab.hosts:
        known = ", ".join(lab.hosts) or "none"
        print_error(console, f"{args.config} has no [hosts.{args.host}] block (hosts: {known})", "host join")
        return 2
    stop = threading.Event()
    restore = stop_on_signals(stop)
    try:
        credentials = Path(args.credentials) if args.credentials else None
        return run_agent(lab, args.host, credentials=credentials, stop=stop)
    finally:
        restore()


COMMANDS = (
    Command("join", "join a running lab from this machine and run the services placed on it", _join, _join_arguments,
            group="host"),
)  # fmt: skip
