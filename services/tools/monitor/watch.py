"""A live read-only view of a running lab (`pushlab monitor`): it only subscribes."""

from __future__ import annotations

import argparse
import threading
import time

from rich.console import Console
from rich.live import Live

from lab_config import load_lab_config
from protocols import keys
from services.runtime.lab_access import lab_client
from services.runtime.stop_signals import stop_on_signals
from services.tools.monitor.lab_view import LabView
from services.tools.monitor.render import render
from services.tools.monitor.wiring import WIRING

REFRESH_S = 0.5


def run_monitor(args: argparse.Namespace, console: Console) -> int:
    lab = load_lab_config(args.config)
    lab_id = args.lab_id or lab.lab.lab_id
    endpoint = args.connect or lab.bus.hub_endpoint
    view = LabView(lab_id)
    lock = threading.Lock()
    stop = threading.Event()
    stop_on_signals(stop)

    def on_payload(key: str, payload: bytes) -> None:
        with lock:
            view.observe(key, payload, time.monotonic())

    duration = args.duration_s if args.duration_s is not None else (2.0 if args.once else None)
    started = time.monotonic()
    # client mode: one link to the hub, nothing to listen on, nothing published
    client = lab_client(
        lab, "monitor", args.role, connect=endpoint, credential_file=args.credentials, lab_id=lab_id, wiring=WIRING
    )
    with client.open() as bus:
        bus.subscribe_raw(keys.lab_pattern(lab_id), on_payload)
        if args.once or not console.is_terminal:
            stop.wait(duration if duration is not None else 2.0)
            with lock:
                console.print(render(view, time.monotonic(), endpoint))
            return 0
        with Live(console=console, auto_refresh=False) as live:
            while not stop.is_set() and (duration is None or time.monotonic() - started < duration):
                with lock:
                    live.update(render(view, time.monotonic(), endpoint), refresh=True)
                stop.wait(REFRESH_S)
    return 0
