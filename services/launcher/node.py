"""Launcher bus wiring: the lab's hub (a router child process, `services.launcher.hub`), the launcher's own
client session, heartbeats in, service_status, hub_status and its own heartbeat out."""

from __future__ import annotations

import json
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lab_config import LabConfig
from protocols import keys, topics
from protocols.bus import LOG_EVERY, LOG_FIRST, Bus, BusError
from protocols.messages import (
    ClockReply,
    ClockRequest,
    DeniedOperation,
    Heartbeat,
    HostReport,
    HubStatus,
    JoinRequest,
    ServiceStatus,
    now_ns,
)
from services.launcher.host_book import HostBook
from services.launcher.hub import DENIED_PREFIX, READY_LINE, TLS_REFUSED_PREFIX
from services.launcher.hub_denials import TRACE_FILTER
from services.launcher.wiring import WIRING
from services.runtime.bounded_wait import wait_until
from services.runtime.child_process import ChildProcess
from services.runtime.lab_access import hub_listen_endpoints, lab_client
from services.runtime.supervisor import HeartbeatBook

SERVICE_NAME = "launcher"
HUB_NAME = "hub"
HUB_START_S = 15.0  # router open (~0.5 s) + imports; the launcher's session retries this long


class LauncherNode:
    def __init__(self, lab: LabConfig) -> None:
        self.lab = lab
        self.bus: Bus = lab_client(lab, SERVICE_NAME, SERVICE_NAME, wiring=WIRING)
        self.heartbeats = HeartbeatBook()
        self.hosts = HostBook(lab)
        #: set when the lab stops: the launcher's heartbeat says `stopping`, which tells every host agent to stop
        self.stopping = False
        self.period_s = lab.launcher.status_period_s
        self._seq = 0
        self._hub: ChildProcess | None = None
        self._logs_dir = Path(".")  # the session's, once open() has it
        self._hub_ready = threading.Event()
        self._hub_restarts = 0
        self._denied: dict[tuple[str, str, str], int] = {}
        self._tls_refused: dict[str, int] = {}
        self._hub_tail: deque[str] = deque(maxlen=3)  # its last lines: why it did not start
        self._lock = threading.Lock()
        self._log: Callable[[str, str], None] = lambda service, text: None

    def open(self, logs_dir: Path, log: Callable[[str, str], None]) -> None:
        """Start the hub, wait for it, open the launcher's session on it."""
        self._log = log
        self._start_hub(logs_dir)

        def hub_died() -> str | None:
            hub = self._hub
            if hub is None or hub.exit_code() is None:
                return None
            hub.join_output()
            return f"it exited with {hub.exit_code()}: {' | '.join(self._hub_tail)}"

        wait_until(self._hub_ready.is_set, HUB_START_S, f"the hub did not start (see {HUB_NAME}.log)",
                   failed=hub_died, error=BusError)  # fmt: skip
        self.bus.open(retry_for_s=HUB_START_S)
        self.bus.subscribe(topics.HEARTBEAT, self._on_heartbeat)
        if self.lab.hosts:
            self.bus.subscribe(topics.JOIN_REQUEST, self._on_join)
            self.bus.subscribe(topics.HOST_REPORT, self._on_host_report)
        self.bus.serve(topics.HUB_CLOCK, _clock_reply)

    def close(self) -> None:
        self.bus.close()
        if self._hub is not None:
            self._hub.stop(self.lab.launcher.stop_timeout_s)

    # --- the hub -----------------------------------------------------------------------------------------
    def _start_hub(self, logs_dir: Path) -> None:
        self._hub_ready.clear()
        self._hub = ChildProcess(
            HUB_NAME,
            ["services.launcher.hub", "--config", str(Path(self.lab.source).resolve())],
            {"RUST_LOG": TRACE_FILTER},
            logs_dir / f"{HUB_NAME}.log",
            self._on_hub_line,
        )
        self._hub.start()
        self._logs_dir = logs_dir

    def _on_hub_line(self, name: str, line: str) -> None:
        refused = _hub_report(line, TLS_REFUSED_PREFIX, ("reason",))
        if refused is not None:
            (reason,), total = refused
            if self._counted(self._tls_refused, reason, total):
                self._log(HUB_NAME, f"refused a TLS client: {reason} ({total} so far)")
            return
        denied = _hub_report(line, DENIED_PREFIX, ("role", "operation", "key"))
        if denied is not None:
            (role, operation, key), total = denied
            if self._counted(self._denied, (role, operation, key), total):
                self._log(HUB_NAME, f"denied: {role} {operation} on {key} ({total} so far)")
            return
        if line.startswith(READY_LINE):
            # clients reconnect from now, each with hub_reconnect_timeout_s for its first beat through this hub
            self.heartbeats.excuse_silence(reconnect_s=self.lab.launcher.hub_reconnect_timeout_s)
            self._hub_ready.set()
        self._hub_tail.append(line.strip()[:300])
        self._log(HUB_NAME, line)

    def _counted(self, book: dict[Any, int], key: Any, total: int) -> bool:
        """Take the hub's running total for `key`; True when it is worth a line (the first few, then one in
        LOG_EVERY: a hostile client must not fill the log)."""
        with self._lock:
            before = book.get(key, 0)
            book[key] = total
        return before < LOG_FIRST or total // LOG_EVERY > before // LOG_EVERY

    def keep_hub(self) -> None:
        """A hub that exited is started again (clients reconnect and declare again within a second). Until it
        says it is ready no heartbeat can arrive, so no service is killed as hung for that silence."""
        if self._hub is not None and self._hub.exit_code() is not None:
            self._log(SERVICE_NAME, f"hub exited with {self._hub.exit_code()}: starting it again")
            self._hub.join_output()
            self._hub_restarts += 1
            self._start_hub(self._logs_dir)
        if not self._hub_ready.is_set():
            self.heartbeats.excuse_silence(reconnect_s=self.lab.launcher.hub_reconnect_timeout_s)

    def hub_status(self) -> HubStatus:
        with self._lock:
            denied = sorted(self._denied.items(), key=lambda kv: -kv[1])
        return HubStatus(
            listen=hub_listen_endpoints(self.lab),
            access_control=self.lab.bus.access_control,
            pid=self._hub.pid if self._hub is not None else None,
            running=self._hub is not None and self._hub.exit_code() is None,
            restarts=self._hub_restarts,
            denied_total=sum(n for _, n in denied),
            denied=tuple(DeniedOperation(role=r, operation=o, key=k, count=n) for (r, o, k), n in denied[:200]),
        )

    # --- supervision ---------------------------------------------------------------------------------------
    def _on_heartbeat(self, beat: Heartbeat, key: str) -> None:
        if beat.state != "stopping":
            self.heartbeats.record(beat.service, beat.pid, beat.state, detail=beat.detail)

    # --- other hosts --------------------------------------------------------------------------------------------
    def _on_join(self, request: JoinRequest, key: str) -> None:
        reply, line = self.hosts.judge(request, _owner(key), time.monotonic())
        self.bus.publish(topics.JOIN_REPLY, reply)
        if line:
            self._log(SERVICE_NAME, line)

    def _on_host_report(self, report: HostReport, key: str) -> None:
        for line in self.hosts.report(report, _owner(key), time.monotonic()):
            self._log(SERVICE_NAME, line)

    def check_hosts(self, now_s: float) -> None:
        for line in self.hosts.check(now_s, self.lab.launcher.heartbeat_timeout_s):
            self._log(SERVICE_NAME, line)

    def publish(self, statuses: list[ServiceStatus]) -> None:
        for status in statuses:
            self.bus.publish(topics.SERVICE_STATUS, status)
        self.bus.publish(topics.HUB_STATUS, self.hub_status())
        beat = Heartbeat(
            service=SERVICE_NAME, pid=os.getpid(), seq=self._seq, period_s=self.period_s,
            state="stopping" if self.stopping else "ok",
        )  # fmt: skip
        self.bus.publish(topics.HEARTBEAT, beat)
        self._seq += 1


def _hub_report(line: str, prefix: str, fields: tuple[str, ...]) -> tuple[tuple[str, ...], int] | None:
    """The named fields and running total of one of the hub's counted lines (`hub-denied {...}`), else None; a
    line with the prefix that does not parse is None too, and logged as it is."""
    if not line.startswith(prefix):
        return None
    try:
        raw = json.loads(line[len(prefix) :])
        return tuple(str(raw[f]) for f in fields), int(raw["total"])
    except (ValueError, KeyError, TypeError):
        return None


def _owner(key: str) -> str:
    """Whose key a message came on (the hub lets each role publish on its own keys only)."""
    parts = keys.split_key(key)
    return parts.service if parts is not None else ""


def _clock_reply(request: ClockRequest) -> ClockReply:
    """t1 as the request reaches the handler, t2 as the reply leaves it: this machine's wall clock (NTP-style)."""
    received = now_ns()
    return ClockReply(sent_ns=request.sent_ns, hub_received_ns=received, hub_sent_ns=max(received, now_ns()))
