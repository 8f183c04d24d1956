"""Round-trip latency and echo throughput of the typed bus next to raw zenoh-python, same run,
same payload bytes, same two processes (this one and a `bus_echo` child)."""

from __future__ import annotations

import os
import statistics
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from protocols import codec, topics
from protocols.bus import Bus, BusEndpoints
from protocols.messages import BusProbe
from services.runtime.bounded_wait import wait_until
from services.runtime.python_process import start_python, stop_process
from services.runtime.service_processes import free_port
from services.tools.bench.bus_echo import raw_keys

LAB_ID = "bench"
BODY_SIZES_BYTES = (0, 1000, 10000)
BLOCK = 100  # round trips per alternating block


@dataclass
class LatencyResult:
    mode: str
    body_bytes: int
    payload_bytes: int
    samples_us: list[float]

    def pct(self, q: float) -> float:
        data = sorted(self.samples_us)
        return data[min(len(data) - 1, int(q * len(data)))]


@dataclass
class ThroughputResult:
    mode: str
    messages: int
    seconds: float

    @property
    def per_s(self) -> float:
        return self.messages / self.seconds if self.seconds > 0 else 0.0


class _Endpoint:
    """One mode's sender and receiver in this process; `send(seq)` then wait for the echo."""

    def __init__(self, send: Callable[[int], None]) -> None:
        self.send = send
        self.arrived = threading.Event()
        self.expected = -1
        self.t_arrival = 0
        self.count = 0

    def on_echo(self, seq: int) -> None:
        self.count += 1
        if seq == self.expected:
            self.t_arrival = time.perf_counter_ns()
            self.arrived.set()

    def round_trip_us(self, seq: int, timeout_s: float = 2.0) -> float:
        self.arrived.clear()
        self.expected = seq
        t0 = time.perf_counter_ns()
        self.send(seq)
        if not self.arrived.wait(timeout_s):
            raise TimeoutError(f"no echo of ping {seq} within {timeout_s} s")
        return (self.t_arrival - t0) / 1000.0


def run_bus_bench(
    count: int, throughput_count: int, progress: Callable[[str], None] = print
) -> tuple[list[LatencyResult], list[ThroughputResult]]:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    echo = start_python(
        "services.tools.bench.bus_echo", "--connect", endpoint, "--lab-id", LAB_ID, stdout=subprocess.PIPE, text=True
    )
    pinned = _pin_apart(echo.pid)
    try:
        with Bus(LAB_ID, "bench", BusEndpoints(listen=(endpoint,))) as bus:
            assert echo.stdout is not None
            if echo.stdout.readline().strip() != "ready":
                raise RuntimeError("echo process did not start")
            if pinned:
                progress(f"this process on cores {sorted(pinned[0])}, the echo process on {sorted(pinned[1])}")
            return _measure(bus, count, throughput_count, progress)
    finally:
        if pinned:
            os.sched_setaffinity(0, pinned[2])
        stop_process(echo)  # SIGTERM, then SIGKILL if a loaded host keeps it past the bound: reaped either way


def _pin_apart(echo_pid: int) -> tuple[set[int], set[int], set[int]] | None:
    """This process (and the threads its Zenoh session starts) on one half of the cores it may use, the echo
    process on the other: where the scheduler puts the two ends (and their Zenoh threads) otherwise changes from
    run to run, and with it the round trip by a third. Returns (ours, the echo's, what we had), or None with
    fewer than two cores."""
    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2:
        return None
    cores = sorted(allowed)
    ours, theirs = set(cores[: len(cores) // 2]), set(cores[len(cores) // 2 :])
    os.sched_setaffinity(0, ours)
    os.sched_setaffinity(echo_pid, theirs)
    return ours, theirs, allowed


def _measure(
    bus: Bus, count: int, throughput_count: int, progress: Callable[[str], None]
) -> tuple[list[LatencyResult], list[ThroughputResult]]:
    ping_key, pong_key = raw_keys(LAB_ID)
    body = {"": ""}
    raw_pub = bus.session.declare_publisher(ping_key, congestion_control=zenoh.CongestionControl.BLOCK)
    typed_pub = bus.publisher(topics.BENCH_PING)
    # the raw baseline sends the very bytes the typed bus would: a BusProbe's JSON, prepared in advance
    raw_payloads: dict[int, bytes] = {}

    def raw_send(seq: int) -> None:
        raw_pub.put(raw_payloads[seq])

    def typed_send(seq: int) -> None:
        typed_pub.put(BusProbe(seq=seq, body=body[""]))

    raw = _Endpoint(raw_send)
    typed = _Endpoint(typed_send)
    # raw side: the seq is read back without validation, as a raw user would (a fixed-offset slice)
    bus.session.declare_subscriber(pong_key, lambda s: raw.on_echo(_seq_of(s.payload.to_bytes())))
    bus.subscribe(topics.BENCH_PONG, lambda m, k: typed.on_echo(m.seq))
    _wait_for_echo(typed)
    latencies: list[LatencyResult] = []
    total = count + 200
    for size in BODY_SIZES_BYTES:
        body[""] = "x" * size
        raw_payloads.clear()
        raw_payloads.update({seq: codec.encode(BusProbe(seq=seq, body=body[""])) for seq in range(total)})
        results = {
            "raw zenoh": LatencyResult("raw zenoh", size, len(raw_payloads[0]), []),
            "typed bus": LatencyResult("typed bus", size, len(raw_payloads[0]), []),
        }
        progress(f"latency, body {size} B: {count} round trips per mode")
        for start in range(0, total, BLOCK):
            for name, ep in (("raw zenoh", raw), ("typed bus", typed)):
                for seq in range(start, min(start + BLOCK, total)):
                    rtt = ep.round_trip_us(seq)
                    if seq >= 200:  # first 200 are warm-up
                        results[name].samples_us.append(rtt)
        latencies.extend(results.values())
    body[""] = "x" * 100
    raw_payloads.clear()
    raw_payloads.update({seq: codec.encode(BusProbe(seq=seq, body=body[""])) for seq in range(throughput_count)})
    throughputs = [
        _throughput("raw zenoh", raw, throughput_count),
        _throughput("typed bus", typed, throughput_count),
    ]
    progress(f"throughput: {throughput_count} echoed messages per mode")
    return latencies, throughputs


def _seq_of(payload: bytes) -> int:
    # {"stamp_ns":...,"seq":N,...}: find the number after "seq":
    start = payload.index(b'"seq":') + 6
    end = payload.index(b",", start)
    return int(payload[start:end])


def _wait_for_echo(ep: _Endpoint) -> None:
    def answered() -> bool:
        try:
            ep.round_trip_us(0, timeout_s=0.2)
            return True
        except TimeoutError:
            return False

    wait_until(answered, 10, "the echo process's first answer", period_s=0.0, error=RuntimeError)


def _throughput(mode: str, ep: _Endpoint, n: int) -> ThroughputResult:
    ep.count = 0
    ep.arrived.clear()
    ep.expected = n - 1
    t0 = time.perf_counter()
    for seq in range(n):
        ep.send(seq)
    if not ep.arrived.wait(30):
        raise TimeoutError(f"{mode}: last of {n} echoes never came ({ep.count} did)")
    return ThroughputResult(mode, ep.count, time.perf_counter() - t0)


def median(values: list[float]) -> float:
    return statistics.median(values)
