"""Run one lab session: hub bus, supervised services, status view, clean stop on Ctrl-C or SIGTERM."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

from rich.console import Console
from rich.live import Live
from rich.markup import escape

from lab_config import LabConfig
from protocols.messages import ServiceStatus
from services.launcher.node import LauncherNode
from services.launcher.status_view import status_table
from services.runtime.lab_session import LabSession, new_session
from services.runtime.stop_signals import stop_on_signals
from services.runtime.supervisor import Supervised, Supervisor

TICK_S = 0.05


class CombinedLog:
    """Every service's output in one file, one prefixed line each, and optionally on the console."""

    def __init__(self, path: Path, console: Console, echo: bool) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = path.open("a", buffering=1)
        self._lock = threading.Lock()
        self._console = console
        self._echo = echo

    def line(self, service: str, text: str) -> None:
        with self._lock:
            if self._file.closed:  # an output pump still draining after the session ended: the line is late
                return
            self._file.write(f"{service:>12} | {text}\n")
        if self._echo:
            self._console.print(f"[cyan]{service:>12}[/] | {escape(text)}", highlight=False, soft_wrap=True)

    def state_change(self, svc: Supervised, old: str) -> None:
        self.line("launcher", f"{svc.name}: {old} -> {svc.state} ({svc.detail})")

    def __enter__(self) -> CombinedLog:
        return self

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            self._file.close()


def run_lab(
    lab: LabConfig,
    *,
    duration_s: float | None = None,
    console: Console | None = None,
    echo_logs: bool = True,
    stop: threading.Event | None = None,
    handle_signals: bool = True,
) -> tuple[LabSession, int]:
    """Run until Ctrl-C / SIGTERM, `duration_s`, or `stop` is set; return the session and an exit code
    (0 clean, 1 if a service failed for good)."""
    console = console or Console()
    session = new_session(lab)
    stop = stop or threading.Event()
    # off: a lab of a farm, run on a thread
    restore_signals = stop_on_signals(stop) if handle_signals else lambda: None
    node = LauncherNode(lab)
    node.hosts.session_id = session.session_id
    try:
        with CombinedLog(session.logs_dir / "combined.log", console, echo_logs) as combined:
            try:
                node.open(session.logs_dir, combined.line)
                combined.line(
                    "launcher", f"session {session.session_id} in {session.directory}; hub {lab.bus.hub_endpoint}"
                )
                supervisor = Supervisor(
                    lab, session, node.heartbeats, combined.line, combined.state_change, elsewhere=node.hosts.state_of
                )
                live = Live(console=console, auto_refresh=False) if console.is_terminal else None
                if live:
                    live.start()
                try:
                    _supervise(lab, session, supervisor, node, live, stop, duration_s)
                finally:
                    combined.line("launcher", "stopping all services")
                    _stop_hosts(lab, node, supervisor, combined)
                    supervisor.stop_all()
                    statuses = _lab_statuses(lab, supervisor, node)
                    node.publish(statuses)
                    if live:
                        live.update(status_table(session.session_id, statuses, 0.0), refresh=True)
                        live.stop()
            finally:
                node.close()  # the hub stops here: its last lines still reach the open log
    finally:
        restore_signals()
    return session, 1 if any(st.state == "failed" for st in statuses) else 0


def _supervise(
    lab: LabConfig,
    session: LabSession,
    supervisor: Supervisor,
    node: LauncherNode,
    live: Live | None,
    stop: threading.Event,
    duration_s: float | None,
) -> None:
    started = time.monotonic()
    next_status = started
    while not stop.is_set():
        now = time.monotonic()
        if duration_s is not None and now - started >= duration_s:
            return
        node.keep_hub()  # before the tick: a hub outage's silence is excused before it is judged
        node.check_hosts(now)
        supervisor.tick(now)
        if now >= next_status:
            statuses = _lab_statuses(lab, supervisor, node, now)
            node.publish(statuses)
            if live:
                live.update(status_table(session.session_id, statuses, now - started), refresh=True)
            next_status = now + lab.launcher.status_period_s
        stop.wait(TICK_S)


def _lab_statuses(
    lab: LabConfig, supervisor: Supervisor, node: LauncherNode, now_s: float | None = None
) -> list[ServiceStatus]:
    """Every enabled service in start order: this machine's from the supervisor, the others' from their hosts."""
    now = time.monotonic() if now_s is None else now_s
    known = {st.service: st for st in supervisor.statuses(now)} | node.hosts.statuses(now)
    return [known[name] for name in lab.enabled_services() if name in known]


def _stop_hosts(lab: LabConfig, node: LauncherNode, supervisor: Supervisor, combined: CombinedLog) -> None:
    """The launcher's heartbeat says `stopping`: each host agent stops its services and reports them stopped.
    Waits (bounded) for the reachable hosts, before this machine's services stop (the recorder hears them end)."""
    if not lab.hosts:
        return
    node.stopping = True
    hosts = node.hosts.reachable_hosts()
    most = max((len(lab.services_on(h)) for h in hosts), default=0)
    deadline = time.monotonic() + lab.launcher.stop_timeout_s * (most + 1) + 2 * lab.launcher.heartbeat_timeout_s
    while time.monotonic() < deadline and not all(node.hosts.all_stopped(h) for h in hosts):
        node.publish(_lab_statuses(lab, supervisor, node))
        time.sleep(lab.launcher.status_period_s / 2)
    left = [h for h in hosts if not node.hosts.all_stopped(h)]
    if left:
        combined.line("launcher", f"hosts {', '.join(left)} did not report their services stopped in time")
    for host, (times, lost_s) in node.hosts.losses().items():
        if times:
            combined.line("launcher", f"host {host} was lost {times} time(s) in this session, {lost_s:.1f} s in all")


def run_lab_driven(lab: LabConfig, drive: Callable[[threading.Event], None]) -> tuple[LabSession, int]:
    """Run `lab` quietly while `drive(stop)` (a bus client on its own thread: the demo, the soak) takes it
    through its work; the lab stops when the driver sets `stop` or returns. Returns the session and exit code."""
    stop = threading.Event()

    def driver() -> None:
        try:
            drive(stop)
        finally:
            stop.set()

    thread = threading.Thread(target=driver, name="lab-driver", daemon=True)
    thread.start()
    session, code = run_lab(lab, console=Console(quiet=True), echo_logs=False, stop=stop)
    thread.join(timeout=30)
    return session, code
