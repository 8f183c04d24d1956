"""What a driver of a running lab (the demo, the soak, the fuzz bench, the tests) hears of the launcher: each
service's supervision state, kept as it arrives. The one status watch: drivers that hear more extend it."""

from __future__ import annotations

import threading
from collections.abc import Sequence

from protocols import topics
from protocols.bus import Bus
from protocols.messages import ServiceStatus


class ServiceStatusWatch:
    """The launcher's latest `ServiceStatus` of every service, kept as it arrives."""

    def __init__(self, bus: Bus) -> None:
        self.lock = threading.Lock()
        self.statuses: dict[str, ServiceStatus] = {}
        bus.subscribe(topics.SERVICE_STATUS, self._status)

    def _status(self, status: ServiceStatus, key: str) -> None:
        with self.lock:
            self.statuses[status.service] = status

    def status(self, service: str) -> ServiceStatus | None:
        with self.lock:
            return self.statuses.get(service)

    def pids_of(self, services: Sequence[str]) -> dict[str, int | None]:
        with self.lock:
            return {s: self.statuses[s].pid if s in self.statuses else None for s in services}

    def running(self, services: Sequence[str]) -> bool:
        with self.lock:
            return all(s in self.statuses and self.statuses[s].state == "running" for s in services)

    def restarts(self) -> dict[str, int]:
        with self.lock:
            return {s: st.restarts for s, st in self.statuses.items() if st.restarts}
