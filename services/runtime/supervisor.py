"""The launcher's supervision loop: start in order, wait for heartbeats, restart what dies, stop cleanly.

No bus code here: heartbeats arrive through a HeartbeatBook the bus wiring fills, statuses leave as
ServiceStatus values the bus wiring publishes.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lab_config import LabConfig
from protocols.messages import ServiceStatus
from protocols.messages.status import SupervisionState
from services.runtime.child_process import ChildProcess
from services.runtime.lab_session import LabSession
from services.runtime.restart_policy import RestartPolicy


class HeartbeatBook:
    """Last heartbeat seen per (service, pid), on the monotonic clock, and whether that process has said
    it is ready (a heartbeat in state ok/degraded); filled from bus threads."""

    def __init__(self) -> None:
        self._seen: dict[tuple[str, int], float] = {}
        self._detail: dict[tuple[str, int], str] = {}
        self._ready: set[tuple[str, int]] = set()
        #: (service, pid) silent since a hub outage: (when the hub came back, seconds it has for a first beat)
        self._reconnecting: dict[tuple[str, int], tuple[float, float]] = {}
        self._lock = threading.Lock()

    def record(self, service: str, pid: int, state: str, now_s: float | None = None, detail: str = "") -> None:
        with self._lock:
            self._seen[(service, pid)] = time.monotonic() if now_s is None else now_s
            self._detail[(service, pid)] = detail
            self._reconnecting.pop((service, pid), None)
            if state in ("ok", "degraded"):
                self._ready.add((service, pid))

    def excuse_silence(self, now_s: float | None = None, reconnect_s: float = 0.0) -> None:
        """The bus itself was down (the hub exited and is starting again): no heartbeat could arrive, so the
        silence so far is the bus's, not any service's. Every process's clock starts again now, and each has
        `reconnect_s` (at least a heartbeat timeout) for its first beat through the new hub (its client session
        reconnects, which takes longer on a loaded machine); after that beat a silence counts as before."""
        with self._lock:
            now = time.monotonic() if now_s is None else now_s
            for key in self._seen:
                self._seen[key] = now
                self._reconnecting[key] = (now, reconnect_s)

    def hung_for(self, service: str, pid: int | None, timeout_s: float, now_s: float) -> float | None:
        """How long the process has been silent, when that is longer than it may be: `timeout_s` since its last
        beat, or, with no beat since a hub outage, the larger of that and its reconnect time. Else None."""
        key = (service, pid or -1)
        with self._lock:
            seen = self._seen.get(key)
            if seen is None:
                return None
            back = self._reconnecting.get(key)
            limit = timeout_s if back is None else max(timeout_s, back[1])
            silent = now_s - (seen if back is None else back[0])
            return silent if silent > limit else None

    def last(self, service: str, pid: int | None) -> float | None:
        if pid is None:
            return None
        with self._lock:
            return self._seen.get((service, pid))

    def detail(self, service: str, pid: int | None) -> str:
        """What the service's last heartbeat said about itself."""
        with self._lock:
            return self._detail.get((service, pid or -1), "")

    def is_ready(self, service: str, pid: int | None) -> bool:
        with self._lock:
            return (service, pid) in self._ready


@dataclass
class Supervised:
    name: str
    child: ChildProcess
    policy: RestartPolicy
    state: SupervisionState = "pending"
    restarts: int = 0
    restart_at_s: float = 0.0
    exit_code: int | None = None
    detail: str = ""
    last_beat_s: float | None = field(default=None)


def service_command(lab: LabConfig, name: str) -> list[str]:
    """The module and arguments a service runs with (`python -m` of this interpreter)."""
    return [lab.service_modules[name], "--config", str(Path(lab.source).resolve()), "--service", name]


#: the state of a service this supervisor does not run (placed on another host), None while nobody knows it
StateElsewhere = Callable[[str], SupervisionState | None]


class Supervisor:
    """Supervises the lab's services placed on one machine (`host`, default the launcher's). Start order spans
    machines: a service starts once every service before it in the lab file is up, here or `elsewhere`."""

    def __init__(
        self,
        lab: LabConfig,
        session: LabSession,
        heartbeats: HeartbeatBook,
        on_line: Callable[[str, str], None],
        on_change: Callable[[Supervised, str], None],
        *,
        host: str | None = None,
        elsewhere: StateElsewhere = lambda name: None,
        env: dict[str, str] | None = None,
    ) -> None:
        self.lab = lab
        self.config = lab.launcher
        self.host = host or lab.launcher.host_name
        self.heartbeats = heartbeats
        self.on_change = on_change
        self.elsewhere = elsewhere
        child_env = {**session.env(), **(env or {})}
        self.services = [
            Supervised(
                name,
                ChildProcess(name, service_command(lab, name), child_env, session.logs_dir / f"{name}.log", on_line),
                RestartPolicy(self.config),
            )
            for name in lab.services_on(self.host)
        ]

    # --- one step of the loop -----------------------------------------------------------------------
    def tick(self, now_s: float | None = None) -> None:
        now = time.monotonic() if now_s is None else now_s
        here = {svc.name: svc for svc in self.services}
        earlier_up = True
        for name in self.lab.enabled_services():
            svc = here.get(name)
            if svc is not None:
                self._step(svc, now, earlier_up)
            state = svc.state if svc is not None else self.elsewhere(name)
            earlier_up = earlier_up and state in ("running", "failed")

    def _step(self, svc: Supervised, now: float, earlier_up: bool) -> None:
        code = svc.child.exit_code()
        if svc.state == "pending" and earlier_up:
            self._start(svc, now)
        elif svc.state in ("starting", "running") and code is not None:
            svc.child.join_output()
            self._exited(svc, now, code)
        elif svc.state == "starting":
            svc.last_beat_s = self.heartbeats.last(svc.name, svc.child.pid)
            if self.heartbeats.is_ready(svc.name, svc.child.pid):
                self._set(svc, "running", f"pid {svc.child.pid}")
            elif now - svc.child.started_at_s > self.config.startup_timeout_s:
                svc.child.signal(signal.SIGKILL)
                svc.detail = f"no heartbeat within {self.config.startup_timeout_s:g} s: killed"
        elif svc.state == "running":
            svc.last_beat_s = self.heartbeats.last(svc.name, svc.child.pid)
            silent = self.heartbeats.hung_for(svc.name, svc.child.pid, self.config.heartbeat_timeout_s, now)
            if silent is not None:
                svc.child.signal(signal.SIGKILL)
                svc.detail = f"silent for {silent:.1f} s: killed as hung"
        elif svc.state == "restarting" and now >= svc.restart_at_s:
            self._start(svc, now)

    def _start(self, svc: Supervised, now: float) -> None:
        svc.child.start()
        svc.exit_code = None
        self._set(svc, "starting", f"pid {svc.child.pid}")

    def _exited(self, svc: Supervised, now: float, code: int) -> None:
        svc.exit_code = code
        why = svc.detail if "killed" in svc.detail else f"exited with {_describe_exit(code)}"
        delay = svc.policy.on_exit(now, now - svc.child.started_at_s)
        if delay is None:
            self._set(svc, "failed", f"{why}; restart limit {self.config.restart_limit_count} reached")
            return
        svc.restarts += 1
        svc.restart_at_s = now + delay
        self._set(svc, "restarting", f"{why}; restart in {delay:.2f} s")

    def _set(self, svc: Supervised, state: SupervisionState, detail: str) -> None:
        old, svc.state, svc.detail = svc.state, state, detail
        self.on_change(svc, old)

    # --- views and shutdown -------------------------------------------------------------------------
    def statuses(self, now_s: float | None = None) -> list[ServiceStatus]:
        now = time.monotonic() if now_s is None else now_s
        out = []
        for svc in self.services:
            age = None if svc.last_beat_s is None or svc.state != "running" else max(0.0, now - svc.last_beat_s)
            out.append(
                ServiceStatus(
                    service=svc.name,
                    state=svc.state,
                    pid=svc.child.pid if svc.state in ("starting", "running") else None,
                    restarts=svc.restarts,
                    last_heartbeat_age_s=age,
                    exit_code=svc.exit_code,
                    detail=self._detail(svc),
                    host=self.host,
                )
            )
        return out

    def _detail(self, svc: Supervised) -> str:
        """A running service's own word from its heartbeat; otherwise the supervisor's."""
        if svc.state == "running":
            return self.heartbeats.detail(svc.name, svc.child.pid) or svc.detail
        return svc.detail

    def stop_all(self) -> None:
        """Stop in reverse start order, so the recorder (first) hears everyone else's last words."""
        for svc in reversed(self.services):
            if svc.child.proc is not None and svc.child.exit_code() is None:
                code = svc.child.stop(self.config.stop_timeout_s)
                svc.exit_code = code
            if svc.state != "failed":
                self._set(
                    svc,
                    "stopped",
                    f"exit {_describe_exit(svc.exit_code)}" if svc.exit_code is not None else "",
                )


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "unknown"
    if code < 0:
        try:
            return signal.Signals(-code).name
        except ValueError:
            return f"signal {-code}"
    return f"code {code}"
