"""The launcher's book of the lab's other machines: who may join (their role, their lab file, what they would
run), the services each host agent reports, and which hosts have gone silent (their services `unreachable`).

Pure: join requests and reports in, verdicts, log lines and statuses out; the bus wiring (`node.py`) feeds it."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from lab_config import LabConfig
from lab_config.hosts_block import host_role
from protocols.messages import HostReport, JoinReply, JoinRequest, ServiceStatus
from protocols.messages.status import SupervisionState


@dataclass
class _Host:
    agent_pid: int
    joined_s: float
    last_report_s: float
    report: HostReport | None = None
    lost_since_s: float | None = None
    losses: int = 0
    down_total_s: float = 0.0
    statuses: dict[str, ServiceStatus] = field(default_factory=dict)


class HostBook:
    def __init__(self, lab: LabConfig, session_id: str = "") -> None:
        self.lab = lab
        self.session_id = session_id
        self._hosts: dict[str, _Host] = {}
        self._lock = threading.Lock()

    # --- joins -------------------------------------------------------------------------------------------------
    def judge(self, request: JoinRequest, owner: str, now_s: float) -> tuple[JoinReply, str]:
        """The verdict on a join heard on `owner`'s key (the hub lets a role publish on its own key only, so the
        owner is who asks), and the line for the launcher's log."""
        reason = self._refusal(request, owner)
        placed = tuple(self.lab.services_on(request.host)) if request.host in self.lab.hosts else ()
        if reason:
            reply = JoinReply(
                host=request.host, agent_pid=request.agent_pid, accepted=False, reason=reason,
                session_id=self.session_id, services=placed,
            )  # fmt: skip
            return reply, f"host {request.host} (agent pid {request.agent_pid}, role {owner}) refused: {reason}"
        with self._lock:
            old = self._hosts.get(request.host)
            if old is not None and old.agent_pid == request.agent_pid:
                line = ""  # the same agent asking again (it had not heard the reply yet)
            else:
                again = f" (its agent restarted: was pid {old.agent_pid})" if old is not None else ""
                self._hosts[request.host] = _Host(request.agent_pid, now_s, now_s)
                if old is not None:  # the host's record of losses outlives its agent
                    ongoing = now_s - old.lost_since_s if old.lost_since_s is not None else 0.0
                    self._hosts[request.host].losses = old.losses
                    self._hosts[request.host].down_total_s = old.down_total_s + ongoing
                line = f"host {request.host} joined: agent pid {request.agent_pid}, runs {', '.join(placed)}{again}"
        what = f"joined session {self.session_id}: runs {', '.join(placed) or 'nothing'}"
        reply = JoinReply(
            host=request.host, agent_pid=request.agent_pid, accepted=True, reason=what, session_id=self.session_id,
            services=placed,
        )  # fmt: skip
        return reply, line

    def _refusal(self, request: JoinRequest, owner: str) -> str:
        if request.host not in self.lab.hosts:
            known = ", ".join(self.lab.hosts) or "none"
            return f"the lab file has no host {request.host!r} (hosts: {known})"
        if owner != host_role(request.host):
            return (
                f"role {owner} asked to run host {request.host}'s services ({', '.join(request.services)}): a host "
                "agent may start only the services placed on its own host"
            )
        if request.lab_digest != self.lab.digest:
            return (
                f"its lab file differs from the hub's (digest {request.lab_digest[:12]} against "
                f"{self.lab.digest[:12]} of {self.lab.source}): copy the launcher's lab file to that host"
            )
        placed = self.lab.services_on(request.host)
        if list(request.services) != placed:
            return (
                f"it would start {', '.join(request.services) or 'nothing'}, the lab file places "
                f"{', '.join(placed) or 'nothing'} on it"
            )
        return ""

    # --- reports -----------------------------------------------------------------------------------------------
    def report(self, report: HostReport, owner: str, now_s: float) -> list[str]:
        """Take an agent's report; returns lines for the log when it says something new (a host back, a service's
        state changed), or why it was ignored (not its key)."""
        if owner != host_role(report.host):
            return [f"ignored a report naming host {report.host} on the key of {owner}"]
        with self._lock:
            host = self._hosts.get(report.host)
            if host is None or host.agent_pid != report.agent_pid:
                return []  # an agent that has not joined (yet, or any more): its join decides
            before = {name: st.state for name, st in host.statuses.items()}
            lines = [
                f"{s.service} on {report.host}: {before.get(s.service, 'pending')} -> {s.state} ({s.detail})"
                for s in report.statuses
                if before.get(s.service, "pending") != s.state
            ]
            line = ""
            if host.lost_since_s is not None:
                gone = now_s - host.lost_since_s
                host.down_total_s += gone
                line = (
                    f"host {report.host} back after {gone:.1f} s (its agent lost the launcher {report.link_losses} "
                    f"time(s)); its services: " + ", ".join(f"{s.service} {s.state}" for s in report.statuses)
                )
                host.lost_since_s = None
            host.last_report_s = now_s
            host.report = report
            host.statuses = {s.service: s for s in report.statuses}
            return [line, *lines] if line else lines

    def check(self, now_s: float, timeout_s: float) -> list[str]:
        """Hosts whose agent has been silent longer than `timeout_s` are lost (once): lines for the log."""
        lines = []
        with self._lock:
            for name, host in self._hosts.items():
                silent = now_s - host.last_report_s
                if host.lost_since_s is None and silent > timeout_s:
                    host.lost_since_s = host.last_report_s + timeout_s
                    host.losses += 1
                    services = ", ".join(self.lab.services_on(name))
                    lines.append(
                        f"host {name} lost: no report from its agent (pid {host.agent_pid}) for {silent:.1f} s; "
                        f"{services} unreachable"
                    )
        return lines

    # --- views -------------------------------------------------------------------------------------------------
    def state_of(self, service: str) -> SupervisionState | None:
        """A remote service's state as its host last said, `unreachable` while the host is lost."""
        name = self.lab.host_of(service)
        with self._lock:
            host = self._hosts.get(name)
            if host is None:
                return None
            if host.lost_since_s is not None:
                return "unreachable"
            status = host.statuses.get(service)
            return status.state if status is not None else "pending"

    def statuses(self, now_s: float) -> dict[str, ServiceStatus]:
        """Every service placed on another host, as the launcher tells it."""
        out = {}
        with self._lock:
            for name in self.lab.hosts:
                host = self._hosts.get(name)
                for service in self.lab.services_on(name):
                    out[service] = _status(service, name, host, now_s)
        return out

    def reachable_hosts(self) -> list[str]:
        with self._lock:
            return [name for name, h in self._hosts.items() if h.lost_since_s is None]

    def all_stopped(self, host: str) -> bool:
        """Whether the host's agent reports every one of its services ended (stopped or failed)."""
        with self._lock:
            h = self._hosts.get(host)
            if h is None:
                return True
            placed = self.lab.services_on(host)
            return all(h.statuses.get(s) is not None and h.statuses[s].state in ("stopped", "failed") for s in placed)

    def losses(self) -> dict[str, tuple[int, float]]:
        """Per host: times lost, seconds lost in all."""
        with self._lock:
            return {name: (h.losses, h.down_total_s) for name, h in self._hosts.items()}


def _status(service: str, host_name: str, host: _Host | None, now_s: float) -> ServiceStatus:
    if host is None:
        return ServiceStatus(
            service=service, state="pending", restarts=0, detail=f"waiting for host {host_name} to join",
            host=host_name,
        )  # fmt: skip
    reported = host.statuses.get(service)
    if host.lost_since_s is not None:
        gone = now_s - host.lost_since_s
        return ServiceStatus(
            service=service, state="unreachable", restarts=reported.restarts if reported else 0,
            detail=f"host {host_name} lost {gone:.1f} s ago", host=host_name,
        )  # fmt: skip
    if reported is None:
        return ServiceStatus(service=service, state="pending", restarts=0, detail="joined", host=host_name)
    return reported.model_copy(update={"host": host_name})
