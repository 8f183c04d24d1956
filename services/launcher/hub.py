"""The lab's hub, the launcher's first child (`python -m services.launcher.hub --config FILE`): a Zenoh router on
the lab's endpoints with access control (default deny, the allow-list of `protocols.access_policy`), usrpwd
logins against the lab's secrets and TLS for tls/ endpoints. Every session of the lab is its client, so nothing
reaches a service but through here.

Zenoh tells of refused operations only in its access-control trace, which it writes to stdout: this process
takes its own stdout into a pipe, counts the refusals (`hub_denials`) and prints one `hub-denied {json}` line per
refused role, operation and key with the running total (at most one a second each), which the launcher reads;
other lines pass through. With `[farm].router_endpoint`, the lab's traffic is forwarded one way to the farm's
router (the farm sees the lab; nothing from the farm reaches it)."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import threading
from collections.abc import Sequence
from typing import IO

from lab_config import load_lab_config
from protocols import keys
from protocols.bus import Bus, BusEndpoints, BusError, start_zenoh_log
from services.launcher.hub_denials import TRACE_FILTER, DenialBook, TraceReader, tls_refusal
from services.runtime.child_death import die_with_parent
from services.runtime.lab_access import hub_endpoints
from services.runtime.lab_secrets import SecretsError
from services.runtime.stop_signals import stop_on_signals

DENIED_PREFIX = "hub-denied "
TLS_REFUSED_PREFIX = "hub-tls-refused "
READY_LINE = "hub ready"
REPORT_PERIOD_S = 1.0  # one line per refused (role, operation, key) a second at most


def _take_stdout() -> tuple[IO[str], IO[str]]:
    """Point fd 1 (where Zenoh's Rust logger writes) into a pipe; return (pipe reader, the real stdout)."""
    real = os.fdopen(os.dup(1), "w", buffering=1)
    read_fd, write_fd = os.pipe()
    os.dup2(write_fd, 1)
    os.close(write_fd)
    sys.stdout = real
    return os.fdopen(read_fd, "r", errors="replace"), real


def _read_trace(pipe: IO[str], out: IO[str], book: DenialBook, lock: threading.Lock, raw: IO[str] | None) -> None:
    """Read Zenoh's stdout for as long as the hub lives: if this stopped, the pipe would fill and Zenoh's own
    threads would block on their next log line, so no line may end it. TLS refusals are counted like denials (a
    client retrying its handshake would flood the log)."""
    reader = TraceReader()
    for line in pipe:
        try:
            refused = tls_refusal(line)
            if refused is not None:
                with lock:
                    book.tls_refused[refused] += 1
                continue
            if not reader.is_trace(line):
                out.write(line)
                continue
            if raw is not None:
                raw.write(line)
            decision = reader.read(line)
            if decision is not None:
                with lock:
                    book.add(decision)
        except Exception as exc:  # a closed stdout (the launcher gone), a line nobody foresaw: keep draining
            with contextlib.suppress(Exception):
                sys.stderr.write(f"hub: trace line skipped: {exc}\n")


def _report(book: DenialBook, lock: threading.Lock, out: IO[str], reported: dict[tuple[str, str, str], int]) -> None:
    with lock:
        changed = {k: n for k, n in book.denied.items() if reported.get(k) != n}
        tls = {k: n for k, n in book.tls_refused.items() if reported.get(("tls", k, "")) != n}
    for (role, operation, key), total in changed.items():
        out.write(DENIED_PREFIX + json.dumps({"role": role, "operation": operation, "key": key, "total": total}) + "\n")
        reported[(role, operation, key)] = total
    for reason, total in tls.items():
        out.write(TLS_REFUSED_PREFIX + json.dumps({"reason": reason, "total": total}) + "\n")
        reported[("tls", reason, "")] = total


def _farm_uplink(hub: Bus, router_endpoint: str, lab_id: str) -> Bus:
    uplink = Bus(lab_id, "hub", BusEndpoints(connect=(router_endpoint,), mode="client")).open(retry_for_s=30)
    hub.subscribe_raw(keys.lab_pattern(lab_id), lambda key, payload: uplink.session.put(key, payload))
    return uplink


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.launcher.hub")
    parser.add_argument("--config", required=True, help="the lab_config file the launcher runs")
    parser.add_argument("--trace-file", default=None, help="keep Zenoh's access-control trace here (debugging)")
    args = parser.parse_args(argv)
    die_with_parent()
    lab = load_lab_config(args.config)
    stop = threading.Event()
    stop_on_signals(stop)
    pipe, out = _take_stdout()
    book, lock = DenialBook(), threading.Lock()
    raw = open(args.trace_file, "a", buffering=1) if args.trace_file else None  # noqa: SIM115 (lives as long as the hub)
    threading.Thread(target=_read_trace, args=(pipe, out, book, lock, raw), name="acl-trace", daemon=True).start()
    start_zenoh_log(TRACE_FILTER if lab.bus.access_control else "error")
    try:
        hub = Bus(lab.lab.lab_id, "hub", hub_endpoints(lab)).open()
    except (BusError, SecretsError) as exc:
        out.write(f"hub: {exc}\n")
        return 1
    uplink = _farm_uplink(hub, lab.farm.router_endpoint, lab.lab.lab_id) if lab.farm.router_endpoint else None
    access = "access control on (default deny)" if lab.bus.access_control else "access control OFF"
    out.write(f"{READY_LINE}: router on {', '.join(hub.endpoints.listen)}; {access}\n")
    reported: dict[tuple[str, str, str], int] = {}
    try:
        while not stop.wait(REPORT_PERIOD_S):
            _report(book, lock, out, reported)
    finally:
        if uplink is not None:
            uplink.close()
        hub.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
