"""Key expressions: `pushlab/<lab_id>/<service>/<topic>`, lower-case, no leading slash."""

from __future__ import annotations

import re
from typing import NamedTuple

ROOT = "pushlab"
_NAME = re.compile(r"^[a-z0-9][a-z0-9_\-]*$")


class KeyNameError(ValueError):
    """A lab id, service or topic name that cannot appear in a key expression."""


class KeyParts(NamedTuple):
    lab_id: str
    service: str
    topic: str


def check_name(kind: str, value: str) -> str:
    """Return `value` if it is a valid key chunk, else raise naming what is wrong."""
    if not _NAME.match(value):
        raise KeyNameError(f"{kind} {value!r} must be lower-case letters, digits, '_' or '-' (and not start with '_')")
    return value


def make_key(lab_id: str, service: str, topic: str) -> str:
    """The key of one stream or queryable of one service."""
    check_name("lab id", lab_id)
    check_name("service", service)
    for chunk in topic.split("/"):
        check_name("topic", chunk)
    return f"{ROOT}/{lab_id}/{service}/{topic}"


def lab_pattern(lab_id: str) -> str:
    """Everything of one lab (recorder, monitor); wildcards appear only in subscribers."""
    return f"{ROOT}/{check_name('lab id', lab_id)}/**"


def split_key(key: str) -> KeyParts | None:
    """Split a concrete key into lab, service and topic; None if it is not a pushlab key."""
    parts = key.split("/")
    if len(parts) < 4 or parts[0] != ROOT:
        return None
    return KeyParts(parts[1], parts[2], "/".join(parts[3:]))
