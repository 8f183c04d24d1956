"""Put a recorded session back on the bus, at the recorded pace or faster."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from protocols import keys
from protocols.mcap_log import LoggedMessage

#: roles of messages that were valid on the bus as logged
BUS_ROLES = frozenset({"message", "frame_image", "raw"})


def retarget(key: str, lab_id: str | None) -> str:
    """The same key under another lab id (replay a log into a different lab)."""
    if lab_id is None:
        return key
    parts = keys.split_key(key)
    return key if parts is None else keys.make_key(lab_id, parts.service, parts.topic)


def replay(
    messages: Iterable[LoggedMessage],
    put: Callable[[str, bytes], None],
    *,
    rate: float = 1.0,
    lab_id: str | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Publish each message with `put(key, payload)`, spaced by log time / `rate` (0 = no waiting).
    Only what was on pushlab's bus is replayed: not rejected payloads (they were never valid bus messages), not
    foreign channels (another tool's topics) nor messages whose channel record was lost. Returns how many were
    sent."""
    if rate < 0:
        raise ValueError("rate must be >= 0")
    sent = 0
    t0_log: int | None = None
    t0_wall = clock()
    for msg in messages:
        if should_stop():
            break
        if msg.role not in BUS_ROLES:
            continue
        if t0_log is None:
            t0_log = msg.log_time_ns
        if rate > 0:
            due = t0_wall + (msg.log_time_ns - t0_log) / 1e9 / rate
            wait = due - clock()
            if wait > 0:
                sleep(wait)
        put(retarget(msg.key, lab_id), msg.payload)
        sent += 1
    return sent
