"""The host-to-hub clock offset (NTP's estimate): a host 2 s ahead measured within 5 ms over a simulated link
whose two ways queue differently, the shortest round trips trusted, and bad exchanges refused naming what is
wrong."""

import numpy as np
import pytest

from services.runtime.clock_offset import ClockExchange, estimate_offset, measure_offset

OFFSET_NS = 2_000_000_000  # the host's clock runs 2 s ahead of the hub's


class SimulatedLink:
    """A hub on the true clock behind a link whose way out takes 0.2-1 ms and whose way back 0.2-30 ms (a
    queue that fills now and then); the host's clock is the true one plus OFFSET_NS."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.true_ns = 1_700_000_000_000_000_000

    def host_clock(self) -> int:
        return self.true_ns + OFFSET_NS

    def ask(self, t0: int) -> tuple[int, int]:
        assert t0 == self.true_ns + OFFSET_NS
        self.true_ns += int(self.rng.uniform(0.2e6, 1e6))  # the way out
        t1 = self.true_ns
        self.true_ns += int(self.rng.uniform(0.05e6, 0.3e6))  # the hub answers
        t2 = self.true_ns
        queued = self.rng.uniform() < 0.5
        self.true_ns += int(self.rng.uniform(0.2e6, 30e6 if queued else 1e6))  # the way back
        return t1, t2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_host_two_seconds_ahead_is_measured_within_5_ms_over_an_asymmetric_link(seed: int) -> None:
    link = SimulatedLink(seed)
    estimate = measure_offset(link.ask, exchanges_count=16, clock_ns=link.host_clock)
    assert abs(estimate.offset_ns - OFFSET_NS) < 5e6, estimate  # the check
    # the shortest round trips carry little asymmetry: within 0.5 ms, where the mean of all 16 exchanges is off by
    # 1.6-5.1 ms on this link (seeds 0-9)
    assert abs(estimate.offset_ns - OFFSET_NS) < 0.5e6, estimate
    assert abs(estimate.offset_ns - OFFSET_NS) <= estimate.error_bound_ns  # the bound holds
    assert estimate.trusted_count == 4 and estimate.exchanges_count == 16
    assert estimate.hub_time_ns(link.host_clock()) == pytest.approx(link.true_ns, abs=5e6)


def test_the_shortest_round_trips_are_trusted() -> None:
    fast = ClockExchange(sent_ns=1000, hub_received_ns=600, hub_sent_ns=700, received_ns=1200)  # offset 450
    slow = ClockExchange(sent_ns=1000, hub_received_ns=600, hub_sent_ns=700, received_ns=9000)  # offset 4350
    assert fast.round_trip_ns == 100 and fast.offset_ns == pytest.approx(450)
    estimate = estimate_offset([slow, fast, slow, slow])
    assert estimate.offset_ns == pytest.approx(450) and estimate.error_bound_ns == 50
    assert estimate.shortest_round_trip_ns == 100


def test_bad_exchanges_are_refused_naming_what_is_wrong() -> None:
    with pytest.raises(ValueError, match="before the request left"):
        ClockExchange(sent_ns=10, hub_received_ns=5, hub_sent_ns=6, received_ns=9)
    with pytest.raises(ValueError, match=r"hub answered .* before the request arrived"):
        ClockExchange(sent_ns=10, hub_received_ns=6, hub_sent_ns=5, received_ns=20)
    for bad in (float("nan"), 1.5, True, None):
        with pytest.raises(ValueError, match="hub_received_ns must be integer nanoseconds"):
            ClockExchange(sent_ns=1, hub_received_ns=bad, hub_sent_ns=2, received_ns=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no exchanges"):
        estimate_offset([])
    ok = ClockExchange(1, 1, 1, 1)
    for fraction in (0.0, -1.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="keep_fraction"):
            estimate_offset([ok], keep_fraction=fraction)
    with pytest.raises(ValueError, match="exchanges_count"):
        measure_offset(lambda t0: (t0, t0), exchanges_count=0)
