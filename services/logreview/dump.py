"""`pushlab logs cat`: one JSON line per message; frames shown by their header, pixels by size."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator

from protocols import codec
from protocols.mcap_log import LoggedMessage
from protocols.topics import stream_for_key


def dump_lines(messages: Iterable[LoggedMessage]) -> Iterator[str]:
    for msg in messages:
        record: dict[str, object] = {"log_time_ns": msg.log_time_ns, "key": msg.key}
        topic = stream_for_key(msg.key)
        if msg.role == "frame_image":
            header, data = codec.decode_frame(msg.payload)
            record["frame"] = json.loads(codec.encode(header))
            record["image_bytes"] = len(data)
        elif msg.role in ("message", "raw"):
            try:
                record["message"] = json.loads(msg.payload)
            except ValueError:
                record["payload_bytes"] = len(msg.payload)
        else:
            record["rejected_payload"] = msg.payload[:200].decode(errors="replace")
        if topic is not None:
            record["type"] = topic.model.__name__
        yield json.dumps(record, separators=(",", ":"))
