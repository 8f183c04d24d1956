"""The clock offset measured over a real loopback link: a UDP 'hub' on the true clock answers (t1, t2); a host
whose clock is 2 s ahead measures itself within 5 ms of that (the issue's clock check, before a host agent
carries it over the bus)."""

import socket
import struct
import threading
import time
from collections.abc import Iterator

import pytest

from services.runtime.clock_offset import measure_offset

OFFSET_NS = 2_000_000_000
WIRE = struct.Struct("!qqq")  # t0 echoed, t1, t2


@pytest.fixture
def udp_hub() -> Iterator[tuple[str, int]]:
    server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    server.bind(("127.0.0.1", 0))  # a free port the kernel picks
    server.settimeout(0.2)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                data, peer = server.recvfrom(64)
            except TimeoutError:
                continue
            t1 = time.time_ns()
            (t0,) = struct.unpack("!q", data)
            server.sendto(WIRE.pack(t0, t1, time.time_ns()), peer)

    thread = threading.Thread(target=serve, name="udp-hub", daemon=True)
    thread.start()
    yield server.getsockname()
    stop.set()
    thread.join(timeout=5)
    server.close()


def test_a_host_two_seconds_ahead_measures_its_offset_over_loopback_within_5_ms(udp_hub: tuple[str, int]) -> None:
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(2.0)  # a lost datagram fails the test instead of hanging it

    def ask(t0: int) -> tuple[int, int]:
        client.sendto(struct.pack("!q", t0), udp_hub)
        echoed, t1, t2 = WIRE.unpack(client.recv(64))
        assert echoed == t0
        return t1, t2

    try:
        estimate = measure_offset(ask, exchanges_count=32, clock_ns=lambda: time.time_ns() + OFFSET_NS)
    finally:
        client.close()
    assert abs(estimate.offset_ns - OFFSET_NS) < 5e6, estimate
    assert estimate.error_bound_ns < 5e6, estimate
    shortest_us = estimate.shortest_round_trip_ns / 1e3
    print(f"offset measured {estimate.offset_ns / 1e6:.3f} ms (true {OFFSET_NS / 1e6:.0f} ms), "
          f"bound {estimate.error_bound_ns / 1e3:.0f} us, shortest round trip {shortest_us:.0f} us")  # fmt: skip
