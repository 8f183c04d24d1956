"""Host agent bus wiring: its session (as `host-<name>`), the join, what it hears of the launcher and the lab's
other services, its reports and its clock measurements."""

from __future__ import annotations

import threading
import time
from collections import deque

from lab_config import LabConfig
from lab_config.hosts_block import host_role
from protocols import topics
from protocols.bus import Bus, BusError
from protocols.messages import (
    ClockRequest,
    Heartbeat,
    HostReport,
    JoinReply,
    JoinRequest,
    ServiceStatus,
    now_ns,
)
from protocols.messages.status import SupervisionState
from services.host_agent.wiring import WIRING
from services.runtime.clock_offset import OffsetEstimate, measure_offset
from services.runtime.lab_access import lab_client
from services.runtime.supervisor import HeartbeatBook

LAUNCHER = "launcher"
JOIN_REPEAT_S = 1.0  # a join is a best-effort put: asked again until the verdict is heard
CLOCK_QUERY_TIMEOUT_S = 2.0
RECENT_ESTIMATES = 8


class HostAgentNode:
    def __init__(self, lab: LabConfig, host: str, role_host: str, pid: int) -> None:
        self.lab = lab
        self.host = host
        self.pid = pid
        self.role = host_role(role_host)
        self.bus: Bus = lab_client(lab, self.role, self.role, wiring=WIRING)
        self.heartbeats = HeartbeatBook()
        self._others: dict[str, SupervisionState] = {}
        self._verdict: JoinReply | None = None
        self._verdict_heard = threading.Event()
        self._launcher_seen_s: float | None = None
        self.launcher_stopping = False
        #: the recent measurements; the one reported is the one with the smallest error bound (NTP keeps the best of
        #: its last eight too): a measurement made while the link queued is outweighed by a calm one
        self._estimates: deque[OffsetEstimate] = deque(maxlen=RECENT_ESTIMATES)
        self._seq = 0
        self._lock = threading.Lock()

    def open(self, retry_for_s: float) -> None:
        self.bus.open(retry_for_s=retry_for_s)
        self.bus.subscribe(topics.HEARTBEAT, self._on_heartbeat)
        self.bus.subscribe(topics.SERVICE_STATUS, self._on_status)
        self.bus.subscribe(topics.JOIN_REPLY, self._on_verdict)

    def close(self) -> None:
        self.bus.close()

    # --- joining -----------------------------------------------------------------------------------------------
    def join(self, services: list[str], timeout_s: float, stop: threading.Event) -> JoinReply | None:
        """Ask until the launcher answers this agent (None: no answer within `timeout_s`, or stopped)."""
        request = JoinRequest(host=self.host, lab_digest=self.lab.digest, agent_pid=self.pid, services=tuple(services))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not stop.is_set():
            self.bus.publish(topics.JOIN_REQUEST, request)
            if self._verdict_heard.wait(JOIN_REPEAT_S):
                return self._verdict
        return None

    def _on_verdict(self, reply: JoinReply, key: str) -> None:
        if reply.host == self.host and reply.agent_pid == self.pid and not self._verdict_heard.is_set():
            self._verdict = reply
            self._verdict_heard.set()

    # --- what it hears -----------------------------------------------------------------------------------------
    def _on_heartbeat(self, beat: Heartbeat, key: str) -> None:
        if beat.service == LAUNCHER:
            with self._lock:
                self._launcher_seen_s = time.monotonic()
                self.launcher_stopping = self.launcher_stopping or beat.state == "stopping"
        elif beat.state != "stopping":
            self.heartbeats.record(beat.service, beat.pid, beat.state, detail=beat.detail)

    def _on_status(self, status: ServiceStatus, key: str) -> None:
        if status.host != self.host:
            with self._lock:
                self._others[status.service] = status.state

    def state_of(self, service: str) -> SupervisionState | None:
        """A service on another machine, as the launcher last said."""
        with self._lock:
            return self._others.get(service)

    def launcher_silent_s(self, now_s: float) -> float | None:
        """Seconds since the launcher's last heartbeat (None: never heard)."""
        with self._lock:
            return None if self._launcher_seen_s is None else now_s - self._launcher_seen_s

    # --- what it says ------------------------------------------------------------------------------------------
    @property
    def offset(self) -> OffsetEstimate | None:
        with self._lock:
            return min(self._estimates, key=lambda e: e.error_bound_ns) if self._estimates else None

    def report(self, statuses: list[ServiceStatus], silent_s: float, link_losses: int) -> None:
        offset = self.offset
        self.bus.publish(
            topics.HOST_REPORT,
            HostReport(
                host=self.host, agent_pid=self.pid, seq=self._seq, statuses=tuple(statuses),
                clock_offset_ns=None if offset is None else offset.offset_ns,
                clock_error_bound_ns=None if offset is None else offset.error_bound_ns,
                hub_silent_s=max(0.0, silent_s), link_losses=link_losses,
            ),
        )  # fmt: skip
        self._seq += 1

    def measure_clock(self, exchanges_count: int) -> OffsetEstimate:
        """This machine's wall clock against the launcher's machine, over the bus (raises BusError when the
        launcher cannot be reached)."""

        def ask_hub(sent_ns: int) -> tuple[int, int]:
            reply = self.bus.query(topics.HUB_CLOCK, ClockRequest(sent_ns=sent_ns), timeout_s=CLOCK_QUERY_TIMEOUT_S)
            if reply.sent_ns != sent_ns:
                raise BusError(f"clock reply for t0 {reply.sent_ns}, asked {sent_ns}")
            return reply.hub_received_ns, reply.hub_sent_ns

        estimate = measure_offset(ask_hub, exchanges_count, clock_ns=now_ns)
        with self._lock:
            self._estimates.append(estimate)
        return estimate
