"""`pushlab logs cat`: one JSON line per message; frames shown by their header, pixels by size; the type is
the schema the file gives the message (a foreign recording keeps its own)."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator

from protocols import codec
from protocols.mcap_log import LoggedMessage


def dump_lines(messages: Iterable[LoggedMessage]) -> Iterator[str]:
    for msg in messages:
        record: dict[str, object] = {"log_time_ns": msg.log_time_ns, "key": msg.key}
        if msg.role == "frame_image":
            header, data = codec.decode_frame(msg.payload)
            record["frame"] = json.loads(codec.encode(header))
            record["image_bytes"] = len(data)
        elif msg.role == "rejected":
            record["rejected_payload"] = msg.payload[:200].decode(errors="replace")
        else:
            try:
                if msg.encoding != "json":
                    raise ValueError(msg.encoding)
                record["message"] = json.loads(msg.payload)
            except (ValueError, RecursionError):
                record["payload_bytes"] = len(msg.payload)
                record["encoding"] = msg.encoding
        if msg.role not in ("message", "frame_image"):
            record["role"] = msg.role
        if msg.schema_name:
            record["type"] = msg.schema_name
        yield json.dumps(record, separators=(",", ":"))
