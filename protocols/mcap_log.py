"""How bus messages are laid out in a session MCAP, written and read back by the same module.

Every channel carries metadata `pushlab_key` (the bus key) and `pushlab_role`:
- `message`: a declared JSON stream; schema = the message model's JSON schema (`jsonschema`/`json`);
- `frame_header` + `frame_image`: a camera frame split in two: the typed header (JSON) on `<key>/header`
  and the pixels as ROS 2 `sensor_msgs/msg/Image` (CDR) on `<key>`, which Foxglove shows as an image;
- `raw`: a key nobody declared, recorded as it came;
- `rejected`: a payload that failed validation on a declared key, kept as it came so nothing is lost;
- `foxglove`: the lab drawn for Foxglove (`protocols/foxglove_view.py`: a 3-D scene and frames, protobuf in the
  foxglove schemas), derived from the messages above as they are logged; not bus messages (never replayed).

Reading never trusts the file: `read_bus_messages` reads every intact chunk of a damaged file and says what it
skipped; channels pushlab did not write (a ROS 2 bag, another tool's log) come back as role `foreign`, labelled
with their own topic and schema, never with the pushlab type a key would suggest.
"""

from __future__ import annotations

import json
import mmap
import struct
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, NamedTuple

from mcap.writer import Writer

from protocols import codec, foxglove_view, image_cdr, keys
from protocols.foxglove_view import FOXGLOVE_INPUTS, FoxgloveView
from protocols.mcap_recovery import McapWalk, RecoveryReport
from protocols.messages.base import Message
from protocols.messages.camera import CameraFrameHeader
from protocols.topics import StreamTopic, stream_for_key

PROFILE = "pushlab"
ROLE = "pushlab_role"
KEY = "pushlab_key"


@dataclass
class SessionLogWriter:
    """Writes bus payloads into an MCAP stream, one channel per key (and role)."""

    stream: IO[bytes]
    chunk_size_bytes: int = 256 * 1024
    metadata: dict[str, str] = field(default_factory=dict)
    counts: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)
    #: payloads that could not be written at all (key -> count), with the last reason: never raised to the caller
    unwritable: Counter[str] = field(default_factory=Counter)
    last_problem: str = ""
    #: when given, the Foxglove scene and frames are derived from the logged messages and written beside them
    foxglove: FoxgloveView | None = None
    #: publisher (the service in a key) -> its machine's clock minus the hub's, ns: a message's MCAP publish_time
    #: is its own stamp less that offset (when it happened, on the hub's clock); log_time is when it was logged
    clock_offsets_ns: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._writer = Writer(self.stream, chunk_size=self.chunk_size_bytes)
        self._writer.start(profile=PROFILE, library="pushlab")
        if self.metadata:
            self._writer.add_metadata("pushlab_session", self.metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}

    def write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        """Log one bus payload. Never raises: what cannot be logged is counted in `unwritable` (and said in
        `last_problem`), and the file stays readable."""
        try:
            self._write(key, payload, log_time_ns)
        except Exception as exc:
            self.unwritable[key] += 1
            self.last_problem = f"{key}: {len(payload)} bytes: {type(exc).__name__}: {exc}"[:500]

    def _write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        topic = stream_for_key(key)
        if topic is None:
            self._put(self._raw_channel(key, payload, "raw"), payload, log_time_ns)
        elif topic.binary:
            self._write_frame(key, topic, payload, log_time_ns)
        else:
            try:
                message = codec.decode(topic.model, payload)
            except codec.CodecError:
                self.rejected[key] += 1
                self._put(self._raw_channel(key, payload, "rejected"), payload, log_time_ns)
                return
            self._put(self._json_channel(key, topic), payload, log_time_ns, self._happened(key, message.stamp_ns))
            if self.foxglove is not None and topic.model in FOXGLOVE_INPUTS:
                self._write_foxglove(key, message, log_time_ns)
        self.counts[key] += 1

    def _write_foxglove(self, key: str, message: Message, log_time_ns: int) -> None:
        assert self.foxglove is not None
        for topic_name, data in self.foxglove.update(key, message, log_time_ns):
            name, encoding, schema = foxglove_view.schemas()[topic_name]
            channel = self._channel(
                topic_name, foxglove_view.ROLE, topic_name, self._schema(name, encoding, schema), encoding
            )
            self._put(channel, data, log_time_ns)
            self.counts[topic_name] += 1

    def flush(self) -> None:
        """End the chunk in progress and push it to the file: a kill after this loses nothing before it."""
        self._writer.flush()

    def finish(self) -> None:
        self._writer.finish()

    # --- channels ------------------------------------------------------------------------------------
    def _write_frame(self, key: str, topic: StreamTopic, payload: bytes, log_time_ns: int) -> None:
        """Two records, header (JSON) and image (ROS 2 CDR), both encoded before either is written; a frame that
        does not decode, or whose image cannot be put in ROS 2 form, is kept whole on `<key>/rejected`."""
        try:
            header, data = codec.decode_frame(payload)
            if header.encoding in ("png", "jpeg"):
                schema = (image_cdr.COMPRESSED_SCHEMA_NAME, image_cdr.COMPRESSED_SCHEMA)
                image = image_cdr.encode_compressed(header.stamp_ns, header.frame_id, header.encoding, data)
            else:
                schema = (image_cdr.IMAGE_SCHEMA_NAME, image_cdr.IMAGE_SCHEMA)
                image = image_cdr.encode_image(
                    header.stamp_ns, header.frame_id, header.encoding, header.width_px, header.height_px, data
                )
        except (codec.CodecError, struct.error, ValueError, OverflowError):
            self.rejected[key] += 1
            self._put(self._raw_channel(key, payload, "rejected"), payload, log_time_ns)
            return
        header_channel = self._channel(f"{key}/header", "frame_header", key, self._json_schema(topic), "json")
        image_channel = self._channel(
            key, "frame_image", key, self._schema(schema[0], "ros2msg", schema[1].encode()), "cdr"
        )
        happened = self._happened(key, header.stamp_ns)
        self._put(header_channel, codec.encode(header), log_time_ns, happened)
        self._put(image_channel, image, log_time_ns, happened)

    def _json_schema(self, topic: StreamTopic) -> int:
        return self._schema(f"pushlab.{topic.model.__name__}", "jsonschema", codec.json_schema(topic.model))

    def _json_channel(self, key: str, topic: StreamTopic) -> int:
        return self._channel(key, "message", key, self._json_schema(topic), "json")

    def _raw_channel(self, key: str, payload: bytes, role: str) -> int:
        topic = key if role == "raw" else f"{key}/{role}"
        return self._channel(topic, role, key, 0, "json" if _is_json(payload) else "application/octet-stream")

    def _schema(self, name: str, encoding: str, data: bytes) -> int:
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(name=name, encoding=encoding, data=data)
        return self._schemas[name]

    def _channel(self, topic: str, role: str, key: str, schema_id: int, encoding: str) -> int:
        ident = (topic, encoding)
        if ident not in self._channels:
            self._channels[ident] = self._writer.register_channel(
                topic=topic, message_encoding=encoding, schema_id=schema_id, metadata={ROLE: role, KEY: key}
            )
        return self._channels[ident]

    def _happened(self, key: str, stamp_ns: int) -> int:
        """A publisher's stamp on the hub's clock (its host's measured offset taken off)."""
        parts = keys.split_key(key)
        offset = self.clock_offsets_ns.get(parts.service, 0.0) if parts is not None else 0.0
        return max(0, round(stamp_ns - offset))

    def _put(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data, publish_time=publish)


def _is_json(payload: bytes) -> bool:
    try:
        json.loads(payload)
    except (ValueError, RecursionError):
        return False
    return True


# --- reading back ------------------------------------------------------------------------------------
class LoggedMessage(NamedTuple):
    """One message as it was on the bus: its key, when it was logged, the exact bus payload, its role (see the
    module docstring; `foreign` for a channel pushlab did not write, `unlabelled` when the channel's record is
    lost), and the schema name and message encoding the file gives it."""

    key: str
    log_time_ns: int
    payload: bytes
    role: str
    schema_name: str = ""
    encoding: str = "json"
    #: when it happened on the hub's clock: the publisher's stamp less its host's offset (log_time for raw ones)
    publish_time_ns: int = 0


@dataclass
class ReadReport:
    """Filled while reading: what could not be read, and where."""

    recovery: RecoveryReport = field(default_factory=RecoveryReport)
    #: camera frames with only one of their two records readable (the other was in a skipped chunk)
    broken_frames: int = 0

    @property
    def not_mcap(self) -> str:
        return self.recovery.not_mcap

    @property
    def damaged(self) -> bool:
        """Something in the file could not be read (a skipped byte range or half a frame)."""
        return bool(self.recovery.skipped) or self.broken_frames > 0

    @property
    def ends_early(self) -> bool:
        """No footer: the recorder did not finish the file (killed, or still writing)."""
        return not self.recovery.not_mcap and not self.recovery.finished

    def problems(self) -> list[str]:
        """One line per thing the reader had to skip, with byte offsets."""
        skipped = self.recovery.skipped
        lines = [f"bytes {r.start:,}-{r.end:,} ({r.end - r.start:,} bytes) skipped: {r.reason}" for r in skipped]
        if self.broken_frames:
            lines.append(f"{self.broken_frames} camera frame(s) with their header or image in a skipped part")
        if self.recovery.unknown_channel_messages:
            lines.append(
                f"{self.recovery.unknown_channel_messages} message(s) read whose channel record was lost (shown as"
                " <channel N>)"
            )
        return lines


def read_bus_messages(path: str | Path, report: ReadReport | None = None) -> Iterator[LoggedMessage]:
    """Yield the messages of an MCAP file in file order, camera frames reassembled into bus payloads.

    Damage never raises: every intact chunk is read (`protocols.mcap_recovery`) and `report` says what was
    skipped and where. A file that is not an MCAP at all yields nothing and sets `report.not_mcap`.
    """
    report = report if report is not None else ReadReport()
    path = Path(path)
    with open(path, "rb") as stream:
        if path.stat().st_size == 0:
            yield from _logged(McapWalk(b"", report.recovery), report)
            return
        with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            yield from _logged(McapWalk(buf, report.recovery), report)


def _logged(walk: McapWalk, report: ReadReport) -> Iterator[LoggedMessage]:
    pending_headers: dict[str, tuple[CameraFrameHeader, str]] = {}
    for schema, channel, message in walk.messages():
        if channel is None:
            key = f"<channel {message.channel_id}>"
            yield LoggedMessage(key, message.log_time_ns, message.data, "unlabelled", "", "")
            continue
        role = channel.metadata.get(ROLE, "foreign")
        key = channel.metadata.get(KEY, channel.topic) if role != "foreign" else channel.topic
        schema_name = schema.name.removeprefix("pushlab.") if schema is not None else ""
        if role == "frame_header":
            if key in pending_headers:
                report.broken_frames += 1
            try:
                pending_headers[key] = (codec.decode(CameraFrameHeader, message.data), schema_name)
            except codec.CodecError:
                report.broken_frames += 1
            continue
        if role == "frame_image":
            header, header_schema = pending_headers.pop(key, (None, ""))
            try:
                if header is None:
                    raise ValueError("no header")
                payload = codec.encode_frame(header, _frame_pixels(header, message.data))
            except (ValueError, struct.error, codec.CodecError):
                report.broken_frames += 1
                continue
            yield LoggedMessage(
                key, message.log_time_ns, payload, role, header_schema, "pushlab-frame", message.publish_time_ns
            )
            continue
        yield LoggedMessage(
            key, message.log_time_ns, message.data, role, schema_name, channel.message_encoding,
            message.publish_time_ns,
        )  # fmt: skip
    report.broken_frames += len(pending_headers)


def _frame_pixels(header: CameraFrameHeader, cdr: bytes) -> bytes:
    if header.encoding in ("png", "jpeg"):
        return image_cdr.decode_compressed(cdr).data
    return image_cdr.decode_image(cdr).data
