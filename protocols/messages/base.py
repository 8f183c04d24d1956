"""The base every bus message derives from: frozen, strict about unknown fields, stamped."""

from __future__ import annotations

import os
import time

from pydantic import Field

from protocols.values import MAX_STAMP_NS, Value

#: a simulated machine whose wall clock is off by this many nanoseconds (a host agent's test of the lab's time
#: across hosts sets it on that host's processes; unset on real machines, whose clocks are off by themselves)
CLOCK_SKEW_ENV = "PUSHLAB_CLOCK_SKEW_NS"
#: no lab clock is a day off: a larger offset (measured or set) is bad input
MAX_CLOCK_OFFSET_NS = 86_400 * 10**9


def _clock_skew_ns() -> int:
    text = os.environ.get(CLOCK_SKEW_ENV, "").strip()
    if not text:
        return 0
    try:
        skew = int(text)
    except ValueError:
        raise ValueError(f"{CLOCK_SKEW_ENV}={text!r}: not an integer number of nanoseconds") from None
    if abs(skew) > MAX_CLOCK_OFFSET_NS:
        raise ValueError(f"{CLOCK_SKEW_ENV}={skew}: more than a day off; a lab clock is never that wrong")
    return skew


_SKEW_NS = _clock_skew_ns()


def now_ns() -> int:
    """Wall-clock time in nanoseconds since the Unix epoch (the stamp every message carries)."""
    return time.time_ns() + _SKEW_NS


class Message(Value):
    """A typed bus message. Field names carry units (`x_m`, `yaw_rad`, `stamp_ns`); the rules of `Value` hold."""

    stamp_ns: int = Field(
        default_factory=now_ns, ge=0, le=MAX_STAMP_NS, description="wall-clock stamp, ns since the Unix epoch"
    )
