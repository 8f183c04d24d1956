"""`pushlab foxglove`: a running lab, live in the Foxglove app, like `foxglove_bridge` in ROS 2. A Zenoh client
(read-only: it only subscribes) feeds the Foxglove SDK's WebSocket server (subprotocol `foxglove.sdk.v1`) with
no capabilities (clients cannot publish, call services or set parameters), on loopback unless told otherwise.
Channels: the 3-D scene and frames of `protocols/foxglove_view.py`, the camera frames as images, and JSON
channels for plots (push rate, model errors, execution progress), all advertised from the start. The server's
backlog drops the oldest messages for a slow client, so every scene is a whole state, never a delta."""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from lab_config import LabConfig
from protocols import codec, topics
from protocols.foxglove_view import SCENE_TOPIC, TF_TOPIC, FoxgloveView, schemas
from protocols.messages import CameraFrameHeader, Message, ModelAnnouncement, PushSample
from protocols.topics import StreamTopic
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import VIEWER_ROLE

IMAGE_TOPIC = "/camera/image"
RATES_TOPIC = "/pushlab/push_rate"
MODELS_TOPIC = "/pushlab/models"
PROGRESS_TOPIC = "/pushlab/execution_progress"
#: push rate over this window (seconds)
RATE_WINDOW_S = 60.0
BACKLOG_MESSAGES = 256  # per client: a slow viewer loses the oldest, never the newest
#: every channel the bridge serves, advertised from the start
CHANNEL_TOPICS = (SCENE_TOPIC, TF_TOPIC, IMAGE_TOPIC, RATES_TOPIC, MODELS_TOPIC, PROGRESS_TOPIC)


@dataclass
class FoxgloveBridge:
    lab: LabConfig
    lab_id: str
    host: str = "127.0.0.1"
    port: int = 8765
    sent: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        import foxglove

        self._fg = foxglove
        self.context = foxglove.Context()
        sim = self.lab.services.get("sim")
        self.view = FoxgloveView(self.lab.cell, obstacles_on_table=getattr(sim, "obstacles_on_table", True))
        self._channels: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._pushes: deque[float] = deque()
        # every channel before the server: a client is advertised all of them as it connects (a channel made as a
        # client connected could be advertised to it and then refused as unknown when it subscribed: seen under
        # load with the SDK's server)
        for topic in CHANNEL_TOPICS:
            self._channel(topic)
        self.server = foxglove.start_server(
            name=f"pushlab {self.lab_id}", host=self.host, port=self.port, context=self.context,
            capabilities=[], message_backlog_size=BACKLOG_MESSAGES,
        )  # fmt: skip

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.server.port}"

    def _channel(self, topic: str) -> Any:
        if topic not in self._channels:
            fg = self._fg
            if topic in schemas():
                name, encoding, data = schemas()[topic]
                schema = fg.Schema(name=name, encoding=encoding, data=data)
                self._channels[topic] = fg.Channel(
                    topic, schema=schema, message_encoding="protobuf", context=self.context
                )
            elif topic == IMAGE_TOPIC:
                self._channels[topic] = fg.channels.CompressedImageChannel(topic, context=self.context)
            else:
                self._channels[topic] = fg.Channel(topic, message_encoding="json", context=self.context)
        return self._channels[topic]

    def _log(self, topic: str, data: Any, stamp_ns: int) -> None:
        self._channel(topic).log(data, log_time=stamp_ns)
        self.sent[topic] = self.sent.get(topic, 0) + 1

    # --- from the bus ----------------------------------------------------------------------------------------
    def on_message(self, message: Message, key: str) -> None:
        now = time.time_ns()
        with self._lock:
            for topic, data in self.view.update(key, message, now):
                self._log(topic, data, now)
            if isinstance(message, PushSample):
                t = time.monotonic()
                self._pushes.append(t)
                while self._pushes and self._pushes[0] < t - RATE_WINDOW_S:
                    self._pushes.popleft()
                span = max(1.0, t - self._pushes[0]) if len(self._pushes) > 1 else RATE_WINDOW_S
                rate = {"pushes_per_hour": 3600.0 * (len(self._pushes) - 1) / span, "zone": message.zone}
                self._log(RATES_TOPIC, json.dumps(rate).encode(), now)
            elif isinstance(message, ModelAnnouncement):
                record = {"model_id": message.model_id, "architecture": message.architecture,
                          "error_se2_m": message.validation_loss_se2}  # fmt: skip
                self._log(MODELS_TOPIC, json.dumps(record).encode(), now)
            elif key.endswith(f"/{topics.EXECUTION_PROGRESS.name}"):
                self._log(PROGRESS_TOPIC, codec.encode(message), now)

    def on_frame(self, header: CameraFrameHeader, data: bytes, key: str) -> None:
        if header.encoding not in ("jpeg", "png"):
            return  # raw frames: the session log has them as images; live, only encoded ones are sent
        fm = self._fg.messages
        image = fm.CompressedImage(
            timestamp=fm.Timestamp(sec=header.stamp_ns // 10**9, nsec=header.stamp_ns % 10**9),
            frame_id="camera", format=header.encoding, data=data,
        )  # fmt: skip
        with self._lock:
            self._log(IMAGE_TOPIC, image, header.stamp_ns)

    def close(self) -> None:
        self.server.stop()


STREAMS: tuple[StreamTopic, ...] = (
    topics.OBJECT_POSE, topics.GROUND_TRUTH_POSE, topics.PLAN, topics.ARM_STATE, topics.PUSH_SAMPLE, topics.MODEL,
    topics.EXECUTION_PROGRESS, topics.PLACE_OBSTACLES.reply_log,
)  # fmt: skip


def run_bridge(lab: LabConfig, endpoint: str, lab_id: str, host: str, port: int, stop: threading.Event,
               on_ready: Any = lambda bridge: None, credential_file: str | None = None) -> FoxgloveBridge:  # fmt: skip
    """Serve until `stop` is set; returns the bridge (its counts) after closing it."""
    bridge = FoxgloveBridge(lab, lab_id, host, port)
    try:
        # client mode, subscribe only: the bridge cannot move anything in the lab
        client = lab_client(
            lab, "foxglove", VIEWER_ROLE, connect=endpoint, credential_file=credential_file, lab_id=lab_id
        )
        with client.open() as bus:
            for topic in STREAMS:
                bus.subscribe(topic, bridge.on_message)
            bus.subscribe_frames(topics.CAMERA_FRAME, bridge.on_frame)
            on_ready(bridge)
            stop.wait()
    finally:
        bridge.close()
    return bridge
