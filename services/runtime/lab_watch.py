"""What a driver of a running lab (the demo, the soak) hears of the launcher: each service's supervision state."""

from __future__ import annotations

import threading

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

    def running(self, services: list[str]) -> bool:
        with self.lock:
            return all(s in self.statuses and self.statuses[s].state == "running" for s in services)

    def restarts(self) -> dict[str, int]:
        with self.lock:
            return {s: st.restarts for s, st in self.statuses.items() if st.restarts}
