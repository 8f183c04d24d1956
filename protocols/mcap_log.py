"""How bus messages are laid out in a session MCAP, written and read back by the same module.

Every channel carries metadata `pushlab_key` (the bus key) and `pushlab_role`:
- `message`: a declared JSON stream; schema = the message model's JSON schema (`jsonschema`/`json`);
- `frame_header` + `frame_image`: a camera frame split in two: the typed header (JSON) on `<key>/header`
  and the pixels as ROS 2 `sensor_msgs/msg/Image` (CDR) on `<key>`, which Foxglove shows as an image;
- `raw`: a key nobody declared, recorded as it came;
- `rejected`: a payload that failed validation on a declared key, kept as it came so nothing is lost.
"""

from __future__ import annotations

import json
import struct
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, NamedTuple

from mcap.exceptions import InvalidMagic, McapError
from mcap.reader import McapReader, NonSeekingReader, make_reader
from mcap.writer import Writer

from protocols import codec, image_cdr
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

    def __post_init__(self) -> None:
        self._writer = Writer(self.stream, chunk_size=self.chunk_size_bytes)
        self._writer.start(profile=PROFILE, library="pushlab")
        if self.metadata:
            self._writer.add_metadata("pushlab_session", self.metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}

    def write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        topic = stream_for_key(key)
        if topic is None:
            self._put(self._raw_channel(key, payload, "raw"), payload, log_time_ns)
        elif topic.binary:
            self._write_frame(key, topic, payload, log_time_ns)
        else:
            try:
                codec.decode(topic.model, payload)
            except codec.CodecError:
                self.rejected[key] += 1
                self._put(self._raw_channel(key, payload, "rejected"), payload, log_time_ns)
                return
            self._put(self._json_channel(key, topic), payload, log_time_ns)
        self.counts[key] += 1

    def flush(self) -> None:
        """End the chunk in progress and push it to the file: a kill after this loses nothing before it."""
        self._writer.flush()

    def finish(self) -> None:
        self._writer.finish()

    # --- channels ------------------------------------------------------------------------------------
    def _write_frame(self, key: str, topic: StreamTopic, payload: bytes, log_time_ns: int) -> None:
        try:
            header, data = codec.decode_frame(payload)
        except codec.CodecError:
            self.rejected[key] += 1
            self._put(self._raw_channel(key, payload, "rejected"), payload, log_time_ns)
            return
        header_channel = self._channel(f"{key}/header", "frame_header", key, self._json_schema(topic), "json")
        self._put(header_channel, codec.encode(header), log_time_ns)
        if header.encoding in ("png", "jpeg"):
            schema = self._schema(image_cdr.COMPRESSED_SCHEMA_NAME, "ros2msg", image_cdr.COMPRESSED_SCHEMA.encode())
            image = image_cdr.encode_compressed(header.stamp_ns, header.frame_id, header.encoding, data)
        else:
            schema = self._schema(image_cdr.IMAGE_SCHEMA_NAME, "ros2msg", image_cdr.IMAGE_SCHEMA.encode())
            image = image_cdr.encode_image(
                header.stamp_ns, header.frame_id, header.encoding, header.width_px, header.height_px, data
            )
        self._put(self._channel(key, "frame_image", key, schema, "cdr"), image, log_time_ns)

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

    def _put(self, channel_id: int, data: bytes, log_time_ns: int) -> None:
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data, publish_time=log_time_ns)


def _is_json(payload: bytes) -> bool:
    try:
        json.loads(payload)
    except ValueError:
        return False
    return True


# --- reading back ------------------------------------------------------------------------------------
class LoggedMessage(NamedTuple):
    """One bus message as it was on the bus: its key, when it was logged, and the exact bus payload."""

    key: str
    log_time_ns: int
    payload: bytes
    role: str


@dataclass
class ReadReport:
    """Filled while reading: whether the file ended early (a recorder killed mid-write)."""

    truncated: bool = False
    not_mcap: bool = False
    problem: str = ""


def read_bus_messages(path: str | Path, report: ReadReport | None = None) -> Iterator[LoggedMessage]:
    """Yield the bus messages of a session MCAP in file order, frames reassembled into bus payloads.

    A file cut short (no footer, a partial chunk) is read up to its last complete chunk; `report`
    then says so instead of the reader raising.
    """
    report = report if report is not None else ReadReport()
    pending_headers: dict[str, CameraFrameHeader] = {}
    with open(path, "rb") as stream:
        reader = open_reader(stream)
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                role = channel.metadata.get(ROLE, "raw")
                key = channel.metadata.get(KEY, channel.topic)
                if role == "frame_header":
                    pending_headers[key] = codec.decode(CameraFrameHeader, message.data)
                    continue
                if role == "frame_image":
                    header = pending_headers.pop(key, None)
                    if header is None:
                        continue
                    pixels = _frame_pixels(header, message.data)
                    yield LoggedMessage(key, message.log_time, codec.encode_frame(header, pixels), role)
                    continue
                yield LoggedMessage(key, message.log_time, message.data, role)
        except InvalidMagic as exc:
            report.not_mcap = True
            report.problem = f"not an MCAP file ({exc})"
        except (McapError, EOFError, ValueError, OSError, struct.error) as exc:
            report.truncated = True
            report.problem = f"{type(exc).__name__}: {exc}"


_MAGIC = b"\x89MCAP0\r\n"


def is_complete(stream: IO[bytes]) -> bool:
    """True when the file ends with the closing magic (the recorder finished it)."""
    stream.seek(0, 2)
    size = stream.tell()
    if size < 2 * len(_MAGIC):
        stream.seek(0)
        return False
    stream.seek(size - len(_MAGIC))
    done = stream.read(len(_MAGIC)) == _MAGIC
    stream.seek(0)
    return done


def open_reader(stream: IO[bytes]) -> McapReader:
    """The indexed reader for a finished file; the streaming reader for one cut short."""
    return make_reader(stream) if is_complete(stream) else NonSeekingReader(stream)


def _frame_pixels(header: CameraFrameHeader, cdr: bytes) -> bytes:
    if header.encoding in ("png", "jpeg"):
        return image_cdr.decode_compressed(cdr).data
    return image_cdr.decode_image(cdr).data
