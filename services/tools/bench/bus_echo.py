"""The far end of `pushlab bench bus`: a separate process that echoes raw and typed pings."""

from __future__ import annotations

import argparse
import threading

import zenoh

from protocols import keys, topics
from protocols.bus import Bus, BusEndpoints
from services.runtime.stop_signals import stop_on_signals

SERVICE = "bench_echo"


def raw_keys(lab_id: str) -> tuple[str, str]:
    """The baseline's keys: plain zenoh, outside the typed layer on purpose."""
    return keys.make_key(lab_id, "bench", "raw_ping"), keys.make_key(lab_id, SERVICE, "raw_pong")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--lab-id", required=True)
    args = parser.parse_args()
    stop = threading.Event()
    stop_on_signals(stop)
    with Bus(args.lab_id, SERVICE, BusEndpoints(connect=(args.connect,))) as bus:
        ping_key, pong_key = raw_keys(args.lab_id)
        raw_pub = bus.session.declare_publisher(pong_key, congestion_control=zenoh.CongestionControl.BLOCK)
        bus.session.declare_subscriber(ping_key, lambda sample: raw_pub.put(sample.payload))
        pong = bus.publisher(topics.BENCH_PONG)
        bus.subscribe(topics.BENCH_PING, lambda m, k: pong.put(m))
        print("ready", flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
