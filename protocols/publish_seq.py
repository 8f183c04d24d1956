"""A number on every published message, so a subscriber can count what it never received.

Each Bus session draws a random 64-bit publisher id when it opens and numbers its puts per key from 0; the two go
in the Zenoh attachment of every put (16 bytes, little-endian), never in the payload, so a message's bytes are
what they were. A subscriber that sees key K from publisher P jump from n to n + 1 + k lost k messages on the way
(a partition, a hub restart, a dropped frame); a number that goes back means the publisher restarted its count or
reordered, counted apart. Pure: bytes and counts in, counts out."""

from __future__ import annotations

import secrets
import struct
import threading
from collections import Counter
from dataclasses import dataclass, field

_FORMAT = struct.Struct("<QQ")
SIZE_BYTES = _FORMAT.size


def new_publisher_id() -> int:
    return secrets.randbits(64)


def stamp(publisher_id: int, seq: int) -> bytes:
    return _FORMAT.pack(publisher_id, seq)


def read_stamp(attachment: bytes | None) -> tuple[int, int] | None:
    """(publisher id, seq) of an attachment, None when there is none or it is not one of ours (log replay, a
    foreign tool)."""
    if attachment is None or len(attachment) != SIZE_BYTES:
        return None
    publisher, seq = _FORMAT.unpack(attachment)
    return int(publisher), int(seq)


class Numbering:
    """A publisher's next number per key (thread-safe: several threads publish on one session)."""

    def __init__(self, publisher_id: int | None = None) -> None:
        self.publisher_id = new_publisher_id() if publisher_id is None else publisher_id
        self._next: Counter[str] = Counter()
        self._lock = threading.Lock()

    def next_stamp(self, key: str) -> bytes:
        with self._lock:
            seq = self._next[key]
            self._next[key] = seq + 1
        return stamp(self.publisher_id, seq)


@dataclass
class GapCounter:
    """What one subscriber missed, per key: messages lost between the ones it got, numbers that went back."""

    lost: Counter[str] = field(default_factory=Counter)
    out_of_order: Counter[str] = field(default_factory=Counter)
    received: Counter[str] = field(default_factory=Counter)
    _last: dict[tuple[str, int], int] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def observe(self, key: str, attachment: bytes | None) -> int:
        """Take one received message; returns how many were lost just before it on its key and publisher."""
        numbered = read_stamp(attachment)
        with self._lock:
            self.received[key] += 1
            if numbered is None:
                return 0
            publisher, seq = numbered
            last = self._last.get((key, publisher))
            self._last[(key, publisher)] = seq if last is None else max(last, seq)
            if last is None:
                return 0  # the first heard from this publisher: what it sent before we listened is not ours
            if seq <= last:
                self.out_of_order[key] += 1
                return 0
            missed = seq - last - 1
            if missed:
                self.lost[key] += missed
            return missed

    def totals(self) -> tuple[int, int]:
        with self._lock:
            return sum(self.lost.values()), sum(self.out_of_order.values())

    def lost_by_key(self) -> dict[str, int]:
        with self._lock:
            return dict(self.lost)
