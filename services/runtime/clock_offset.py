"""How far a host's clock is from the hub's, estimated the way NTP does (RFC 5905 section 8): a host stamps a
request when it leaves (t0, its clock), the hub stamps it when it arrives (t1) and when the reply leaves (t2, the
hub's clock), the host stamps the reply's arrival (t3). With one-way delays that cannot be negative, the host's
offset (its clock minus the hub's) lies within half the round trip of ((t0 - t1) + (t3 - t2)) / 2; queueing on a
busy link makes the two ways unequal, so the exchanges with the shortest round trips are the ones to trust (NTP's
clock filter). Pure: exchanges in, an estimate out; `measure_offset` takes the round trip as a function, so a bus
queryable, a socket or a test's simulated link can serve it, and the clock as a function, so a test can offset it.

For the multi-host lab (issue "One lab session across several machines"): each host's agent measures its offset
to the hub and publishes it; the recorder stamps every message with the offset-corrected time. Not wired yet."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

#: the share of exchanges (shortest round trips first) whose offsets are trusted; NTP keeps 1 of its last 8
KEEP_FRACTION = 0.25


@dataclass(frozen=True)
class ClockExchange:
    """One request and reply: t0 and t3 on the host's clock, t1 and t2 on the hub's (integer nanoseconds)."""

    sent_ns: int  # t0
    hub_received_ns: int  # t1
    hub_sent_ns: int  # t2
    received_ns: int  # t3

    def __post_init__(self) -> None:
        for name in ("sent_ns", "hub_received_ns", "hub_sent_ns", "received_ns"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"clock exchange: {name} must be integer nanoseconds, got {value!r}")
        if self.received_ns < self.sent_ns:
            raise ValueError(
                f"clock exchange: the reply arrived (t3 {self.received_ns}) before the request left "
                f"(t0 {self.sent_ns}) on the host's clock: it stepped back"
            )
        if self.hub_sent_ns < self.hub_received_ns:
            raise ValueError(
                f"clock exchange: the hub answered (t2 {self.hub_sent_ns}) before the request arrived "
                f"(t1 {self.hub_received_ns}) on its clock"
            )

    @property
    def offset_ns(self) -> float:
        """The host's clock minus the hub's, assuming both ways took as long."""
        return ((self.sent_ns - self.hub_received_ns) + (self.received_ns - self.hub_sent_ns)) / 2.0

    @property
    def round_trip_ns(self) -> int:
        """Time on the link, both ways, the hub's own time excluded: twice the most `offset_ns` can be wrong by."""
        return max(0, (self.received_ns - self.sent_ns) - (self.hub_sent_ns - self.hub_received_ns))


@dataclass(frozen=True)
class OffsetEstimate:
    offset_ns: float  # host clock minus hub clock
    error_bound_ns: float  # the true offset is within this of offset_ns (half the longest trusted round trip)
    shortest_round_trip_ns: int
    exchanges_count: int
    trusted_count: int

    def hub_time_ns(self, host_ns: int) -> int:
        """A time on the host's clock as the hub's clock tells it."""
        return round(host_ns - self.offset_ns)


def estimate_offset(exchanges: Sequence[ClockExchange], keep_fraction: float = KEEP_FRACTION) -> OffsetEstimate:
    """The median offset of the exchanges with the shortest round trips (at least one)."""
    if not exchanges:
        raise ValueError("clock offset: no exchanges to estimate from")
    if not (math.isfinite(keep_fraction) and 0.0 < keep_fraction <= 1.0):
        raise ValueError(f"clock offset: keep_fraction must be in (0, 1], got {keep_fraction}")
    ranked = sorted(exchanges, key=lambda e: e.round_trip_ns)
    trusted = ranked[: max(1, math.ceil(len(ranked) * keep_fraction))]
    return OffsetEstimate(
        offset_ns=float(statistics.median(e.offset_ns for e in trusted)),
        error_bound_ns=max(e.round_trip_ns for e in trusted) / 2.0,
        shortest_round_trip_ns=ranked[0].round_trip_ns,
        exchanges_count=len(exchanges),
        trusted_count=len(trusted),
    )


def measure_offset(
    ask_hub: Callable[[int], tuple[int, int]],
    exchanges_count: int = 16,
    clock_ns: Callable[[], int] = time.time_ns,
) -> OffsetEstimate:
    """`exchanges_count` round trips: `ask_hub(t0)` sends a request stamped t0 and returns the hub's (t1, t2);
    its own failures (a timeout) propagate. `clock_ns` is the host's wall clock."""
    if exchanges_count < 1:
        raise ValueError(f"clock offset: exchanges_count must be >= 1, got {exchanges_count}")
    done = []
    for _ in range(exchanges_count):
        t0 = clock_ns()
        t1, t2 = ask_hub(t0)
        done.append(ClockExchange(t0, t1, t2, clock_ns()))
    return estimate_offset(done)
