"""One host agent's session: join the launcher's lab, start and supervise the services placed on this machine
(start order across machines), report them, follow the launcher through a lost link, stop when the lab stops."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import TextIO

from lab_config import LabConfig
from protocols.bus import BusError
from services.host_agent.node import HostAgentNode
from services.runtime.lab_access import HOST_CREDENTIALS_ENV, HOST_ENV
from services.runtime.lab_session import LabSession
from services.runtime.supervisor import Supervised, Supervisor

TICK_S = 0.05
#: exit codes of `pushlab host join`
REFUSED = 2
NO_LAUNCHER = 3


class AgentLog:
    """The agent's own lines and its services' output, prefixed, in one file (and on stdout)."""

    def __init__(self, path: Path | None, echo: bool = True) -> None:
        self._file: TextIO | None = None
        self._echo = echo
        self._lock = threading.Lock()
        if path is not None:
            self.open(path)

    def open(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with self._lock:
            self._file = path.open("a", buffering=1)

    def line(self, who: str, text: str) -> None:
        out = f"{who:>12} | {text}"
        with self._lock:
            if self._file is not None and not self._file.closed:
                self._file.write(out + "\n")
        if self._echo:
            print(out, flush=True)

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()


def run_agent(
    lab: LabConfig,
    host: str,
    *,
    credentials: Path | None = None,
    stop: threading.Event | None = None,
    echo: bool = True,
) -> int:
    """Run `host`'s part of the lab until the launcher stops it, `stop` is set or the launcher is lost for good.
    Returns 0 after a clean stop, REFUSED when the launcher refused the join, NO_LAUNCHER when none answered or
    it was lost longer than the host's launcher_lost_timeout_s."""
    from services.runtime.lab_secrets import HostCredentials

    stop = stop or threading.Event()
    block = lab.hosts[host]
    bundle = HostCredentials.from_file(credentials) if credentials is not None else None
    # the agent and its children are processes of `host`: its hub endpoint, its bundle's logins
    os.environ[HOST_ENV] = host
    if credentials is not None:
        os.environ[HOST_CREDENTIALS_ENV] = str(credentials.resolve())
    log = AgentLog(None, echo)
    who = f"host {host}"
    placed = lab.services_on(host)
    node = HostAgentNode(lab, host, bundle.host if bundle is not None else host, os.getpid())
    try:
        log.line(who, f"agent pid {os.getpid()} joining the lab {lab.lab.lab_id} at {block.hub_endpoint} "
                 f"as {node.role}: would run {', '.join(placed) or 'nothing'}")  # fmt: skip
        try:
            node.open(retry_for_s=block.join_timeout_s)
        except BusError as exc:
            log.line(who, f"cannot reach the hub: {exc}")
            return NO_LAUNCHER
        verdict = node.join(placed, block.join_timeout_s, stop)
        if verdict is None:
            log.line(who, f"no verdict from the launcher within {block.join_timeout_s:g} s: is the lab up?")
            return NO_LAUNCHER
        if not verdict.accepted:
            log.line(who, f"refused by the launcher: {verdict.reason}")
            return REFUSED
        log.line(who, f"accepted: {verdict.reason}")
        session = LabSession(verdict.session_id, Path(lab.lab.runs_dir) / verdict.session_id / "hosts" / host)
        log.open(session.logs_dir / "combined.log")
        env = {HOST_ENV: host, **({HOST_CREDENTIALS_ENV: os.environ[HOST_CREDENTIALS_ENV]} if credentials else {})}
        supervisor = Supervisor(
            lab, session, node.heartbeats, log.line, lambda svc, old: _state_change(log, svc, old),
            host=host, elsewhere=node.state_of, env=env,
        )  # fmt: skip
        _measure_clock(node, lab, host, log)  # before any service of this host publishes: the log corrects them all
        clock_stop = threading.Event()
        clock = threading.Thread(target=_clock_loop, args=(node, lab, host, clock_stop, log), daemon=True)
        clock.start()
        try:
            return _supervise(lab, host, node, supervisor, stop, log)
        finally:
            clock_stop.set()
            supervisor.stop_all()
            node.report(supervisor.statuses(), 0.0, 0)
            log.line(who, "its services stopped")
    finally:
        node.close()
        log.close()


def _supervise(
    lab: LabConfig, host: str, node: HostAgentNode, supervisor: Supervisor, stop: threading.Event, log: AgentLog
) -> int:
    block = lab.hosts[host]
    who = f"host {host}"
    timeout_s = lab.launcher.heartbeat_timeout_s
    # the launcher beats every status period: a few missed and the link is suspect, well before any service's
    # silence reaches the heartbeat timeout (both cross the same link, so the link must be judged first)
    suspect_s = min(timeout_s / 2, 3 * lab.launcher.status_period_s)
    next_report = time.monotonic()
    link_down_since: float | None = None
    losses = 0
    while not stop.is_set():
        now = time.monotonic()
        silent = node.launcher_silent_s(now)
        if node.launcher_stopping:
            log.line(who, "the launcher stops the lab: stopping its services")
            return 0
        if silent is not None and silent > suspect_s:
            # its services' heartbeats cross the same link: their silence is the link's, not theirs
            node.heartbeats.excuse_silence(reconnect_s=lab.launcher.hub_reconnect_timeout_s)
        if silent is not None and silent > timeout_s:
            if link_down_since is None:
                link_down_since = now - silent
                log.line(who, f"lost the launcher: no heartbeat for {silent:.1f} s; its services go on")
            if silent > block.launcher_lost_timeout_s:
                log.line(who, f"the launcher silent {silent:.0f} s (> {block.launcher_lost_timeout_s:g} s): giving up")
                return NO_LAUNCHER
        elif link_down_since is not None:
            losses += 1
            log.line(who, f"the launcher back after {now - link_down_since:.1f} s")
            link_down_since = None
        supervisor.tick(now)
        if now >= next_report:
            node.report(supervisor.statuses(now), silent or 0.0, losses)
            next_report = now + lab.launcher.status_period_s
        stop.wait(TICK_S)
    log.line(who, "asked to stop")
    return 0


def _state_change(log: AgentLog, svc: Supervised, old: str) -> None:
    log.line("host agent", f"{svc.name}: {old} -> {svc.state} ({svc.detail})")


def _measure_clock(node: HostAgentNode, lab: LabConfig, host: str, log: AgentLog, say_offset: bool = True) -> None:
    try:
        est = node.measure_clock(lab.hosts[host].clock_exchanges_count)
    except (BusError, ValueError) as exc:
        log.line(f"host {host}", f"clock measurement failed: {exc}")
        return
    if say_offset:
        trusted = f"{est.trusted_count}/{est.exchanges_count} trusted"
        bound = f"+/- {est.error_bound_ns / 1e3:.0f} us"
        log.line(f"host {host}", f"clock offset to the hub {est.offset_ns / 1e6:+.3f} ms ({bound}, {trusted})")


def _clock_loop(node: HostAgentNode, lab: LabConfig, host: str, stop: threading.Event, log: AgentLog) -> None:
    """Measures again every clock_period_s (a drifting clock, a stepped one); says only failures."""
    while not stop.wait(lab.hosts[host].clock_period_s):
        _measure_clock(node, lab, host, log, say_offset=False)
