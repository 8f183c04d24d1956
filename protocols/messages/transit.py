"""What the recorder's machine did not receive, and the clocks it corrected: its word on the session log."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import MAX_CLOCK_OFFSET_NS, Message
from protocols.values import Value


class KeyLoss(Value):
    key: str = Field(min_length=1, max_length=400)
    lost_count: int = Field(ge=0, description="messages its publisher numbered that never arrived")
    out_of_order_count: int = Field(default=0, ge=0)


class HostClock(Value):
    host: str = Field(min_length=1, max_length=63)
    offset_ns: float = Field(
        ge=-MAX_CLOCK_OFFSET_NS, le=MAX_CLOCK_OFFSET_NS,
        description="the host's wall clock minus the hub's (its agent's NTP-style estimate)",
    )  # fmt: skip
    error_bound_ns: float = Field(ge=0, le=MAX_CLOCK_OFFSET_NS)


class TransitReport(Message):
    """Published by the recorder every flush: counts over its whole run (a restarted recorder counts anew)."""

    received_count: int = Field(ge=0)
    lost_count: int = Field(ge=0, description="in all keys: numbered messages that never reached the recorder")
    out_of_order_count: int = Field(default=0, ge=0)
    keys: tuple[KeyLoss, ...] = Field(default=(), max_length=200, description="keys with losses, most first")
    hosts: tuple[HostClock, ...] = Field(default=(), max_length=64, description="the offsets its log corrects by")
