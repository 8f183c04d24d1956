"""`pushlab monitor`: a live read-only view of a running lab (also `python -m services.tools.monitor`)."""

from __future__ import annotations

import argparse

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command, duration_s, print_error, whole_number
from services.runtime.stop_signals import stop_on_signals


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG))
    p.add_argument("--connect", default=None, help="bus endpoint (default: the lab_config hub)")
    p.add_argument("--lab-id", default=None)
    p.add_argument("--duration-s", type=duration_s, default=None, help="stop after this many seconds")
    p.add_argument("--once", action="store_true", help="print one snapshot after --duration-s (default 2 s)")
    _login_arguments(p, roles=("viewer", "operator"))


def _login_arguments(p: argparse.ArgumentParser, roles: tuple[str, ...]) -> None:
    p.add_argument(
        "--role", choices=roles, default=roles[0], help="what the hub lets this session do (default: %(default)s)"
    )
    p.add_argument(
        "--credentials",
        default=None,
        help="a credential file from `pushlab keys --export` (another machine); default: this machine's lab secrets",
    )


def _run(args: argparse.Namespace, console: Console) -> int:
    from services.tools.monitor.watch import run_monitor

    return run_monitor(args, console)


MONITOR = Command("monitor", "live read-only view of a running lab", _run, _arguments)


def _foxglove_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG))
    p.add_argument("--connect", default=None, help="bus endpoint (default: the lab_config hub)")
    p.add_argument("--lab-id", default=None)
    p.add_argument("--host", default="127.0.0.1", help="WebSocket address (default loopback only)")
    p.add_argument("--port", type=whole_number(1, 65535), default=8765)
    p.add_argument("--duration-s", type=duration_s, default=None, help="stop after this many seconds")
    _login_arguments(p, roles=("viewer",))


def _foxglove(args: argparse.Namespace, console: Console) -> int:
    import threading

    from lab_config import load_lab_config
    from services.tools.monitor.foxglove_bridge import run_bridge

    lab = load_lab_config(args.config)
    stop = threading.Event()
    stop_on_signals(stop)
    if args.duration_s is not None:
        threading.Timer(args.duration_s, stop.set).start()

    def ready(bridge: object) -> None:
        url = getattr(bridge, "url", "")
        console.print(f"Foxglove: open a connection to {url} (read-only); layout: lab_config/foxglove_layout.json")

    try:
        bridge = run_bridge(lab, args.connect or lab.bus.hub_endpoint, args.lab_id or lab.lab.lab_id, args.host,
                            args.port, stop, ready, credential_file=args.credentials)  # fmt: skip
    except RuntimeError as exc:  # a busy port
        print_error(console, f"{args.host}:{args.port}: {exc}", "foxglove")
        return 2
    console.print(f"sent: {bridge.sent}")
    return 0


COMMANDS = (
    MONITOR,
    Command(
        "foxglove",
        "a running lab live in the Foxglove app (read-only WebSocket bridge)",
        _foxglove,
        _foxglove_arguments,
    ),
)
