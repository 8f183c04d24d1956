"""What the monitor knows about a running lab, built from bus payloads alone (no I/O here)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from protocols import codec, topics
from protocols.keys import split_key
from protocols.messages import ArmState, Heartbeat, HubStatus, LogEvent, ObjectPose, ServiceStatus

RATE_WINDOW_S = 5.0


@dataclass
class ServiceHealth:
    name: str
    last_beat_s: float | None = None
    period_s: float = 0.5
    state: str = "?"
    detail: str = ""
    supervision: ServiceStatus | None = None

    def age_s(self, now_s: float) -> float | None:
        return None if self.last_beat_s is None else now_s - self.last_beat_s

    def alive(self, now_s: float) -> bool:
        age = self.age_s(now_s)
        return age is not None and age < 4 * self.period_s


@dataclass
class KeyTraffic:
    count: int = 0
    stamps_s: deque[float] = field(default_factory=deque)

    def rate_hz(self, now_s: float) -> float:
        while self.stamps_s and now_s - self.stamps_s[0] > RATE_WINDOW_S:
            self.stamps_s.popleft()
        if len(self.stamps_s) < 2:
            return 0.0
        span = max(now_s - self.stamps_s[0], 1e-6)
        return len(self.stamps_s) / span


@dataclass
class LabView:
    lab_id: str
    services: dict[str, ServiceHealth] = field(default_factory=dict)
    traffic: dict[str, KeyTraffic] = field(default_factory=dict)
    arm: ArmState | None = None
    object_pose: ObjectPose | None = None
    hub: HubStatus | None = None
    sample_count: int = 0
    events: deque[LogEvent] = field(default_factory=lambda: deque(maxlen=8))
    invalid_count: int = 0

    def observe(self, key: str, payload: bytes, now_s: float) -> None:
        traffic = self.traffic.setdefault(key, KeyTraffic())
        traffic.count += 1
        traffic.stamps_s.append(now_s)
        topic = topics.stream_for_key(key)
        if topic is None or topic.binary:
            return
        try:
            message = codec.decode(topic.model, payload)
        except codec.CodecError:
            self.invalid_count += 1
            return
        if isinstance(message, Heartbeat):
            health = self._service(message.service)
            health.last_beat_s, health.period_s = now_s, message.period_s
            health.state, health.detail = message.state, message.detail
        elif isinstance(message, ServiceStatus):
            self._service(message.service).supervision = message
        elif isinstance(message, HubStatus):
            self.hub = message
        elif isinstance(message, ArmState):
            self.arm = message
        elif isinstance(message, ObjectPose) and topic is topics.OBJECT_POSE:
            self.object_pose = message
        elif topic is topics.PUSH_SAMPLE:
            self.sample_count += 1
        elif isinstance(message, LogEvent):
            self.events.append(message)

    def _service(self, name: str) -> ServiceHealth:
        return self.services.setdefault(name, ServiceHealth(name))

    def key_rows(self, now_s: float) -> list[tuple[str, int, float]]:
        """(key without the lab prefix, count, rate) for every key seen, sorted."""
        rows = []
        for key, traffic in sorted(self.traffic.items()):
            parts = split_key(key)
            short = f"{parts.service}/{parts.topic}" if parts else key
            rows.append((short, traffic.count, traffic.rate_hz(now_s)))
        return rows
