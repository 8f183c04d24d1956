"""Launcher bus wiring: the lab's hub session, heartbeats in, service_status and its own heartbeat out."""

from __future__ import annotations

import os

from lab_config import LabConfig
from protocols import topics
from protocols.bus import Bus, BusEndpoints
from protocols.messages import Heartbeat, ServiceStatus
from services.launcher.supervisor import HeartbeatBook
from services.launcher.wiring import WIRING

SERVICE_NAME = "launcher"


class LauncherNode:
    def __init__(self, lab: LabConfig) -> None:
        listen: tuple[str, ...] = (lab.bus.hub_endpoint,)
        if lab.bus.remote_listen_endpoint:
            listen += (lab.bus.remote_listen_endpoint,)
        connect = (lab.farm.router_endpoint,) if lab.farm.router_endpoint else ()
        self.bus = Bus(lab.lab.lab_id, SERVICE_NAME, BusEndpoints(listen=listen, connect=connect), wiring=WIRING)
        self.heartbeats = HeartbeatBook()
        self.period_s = lab.launcher.status_period_s
        self._seq = 0

    def open(self) -> None:
        self.bus.open()
        self.bus.subscribe(topics.HEARTBEAT, self._on_heartbeat)

    def close(self) -> None:
        self.bus.close()

    def _on_heartbeat(self, beat: Heartbeat, key: str) -> None:
        if beat.state != "stopping":
            self.heartbeats.record(beat.service, beat.pid, beat.state, detail=beat.detail)

    def publish(self, statuses: list[ServiceStatus]) -> None:
        for status in statuses:
            self.bus.publish(topics.SERVICE_STATUS, status)
        self.bus.publish(
            topics.HEARTBEAT,
            Heartbeat(service=SERVICE_NAME, pid=os.getpid(), seq=self._seq, period_s=self.period_s),
        )
        self._seq += 1
