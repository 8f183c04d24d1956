"""The typed bus between real processes on loopback."""

from __future__ import annotations

import subprocess
import threading

import pytest

from protocols import topics
from protocols.bus import Bus, BusEndpoints, QueryTimeout, RemoteError
from protocols.messages import LocalizeRequest
from services.runtime.python_process import start_python
from tests.helpers import REPO, free_port, wait_for

LAB = "bustest"


@pytest.fixture
def hub():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with Bus(LAB, "hub", BusEndpoints(listen=(endpoint,))) as bus:
        yield bus, endpoint


def _peer(mode, endpoint, *extra):
    return start_python(
        "tests.fixtures.bus_peer", mode, "--connect", endpoint, "--lab-id", LAB, *extra,
        cwd=REPO, stdout=subprocess.PIPE, stderr=None, text=True,
    )  # fmt: skip


def test_malformed_and_wrong_schema_payloads_are_dropped_and_the_subscriber_keeps_going(hub, caplog):
    bus, endpoint = hub
    got = []
    lock = threading.Lock()

    def on_beat(message, key):
        with lock:
            got.append(message.seq)

    sub = bus.subscribe(topics.HEARTBEAT, on_beat)
    proc = _peer("publish", endpoint, "--count", "20")
    try:
        assert proc.stdout.readline().strip() == "published"
        wait_for(lambda: len(got) == 20, 10, "20 valid heartbeats")
        key = topics.HEARTBEAT.key(LAB, "peer")
        wait_for(lambda: bus.rejected[key] == 40, 5, "40 rejected payloads counted")
    finally:
        proc.terminate()
        proc.wait(10)
    assert got == list(range(20))
    assert sub.received == 60 and sub.rejected == 40
    messages = [r.getMessage() for r in caplog.records if r.levelname == "ERROR"]
    assert any(key in m and "Invalid JSON" in m for m in messages)
    assert any(key in m and "seq: Input should be greater than or equal to 0" in m for m in messages)


def test_query_reply_error_and_timeout_across_processes(hub):
    bus, endpoint = hub
    proc = _peer("serve", endpoint)
    try:
        assert proc.stdout.readline().strip() == "serving"
        reply_log = []
        bus.subscribe(topics.LOCALIZE.reply_log, lambda m, k: reply_log.append(m))

        def ask():
            try:
                return bus.query(topics.LOCALIZE, LocalizeRequest(object_id="box"), timeout_s=1.0)
            except QueryTimeout:
                return None

        pose = wait_for(ask, 10, "the queryable to answer")
        assert pose.object_id == "box" and pose.settled and pose.pose.x_m == 0.1
        with pytest.raises(RemoteError, match="RuntimeError: camera unplugged"):
            bus.query(topics.LOCALIZE, LocalizeRequest(object_id="explode"), timeout_s=2.0)
        with pytest.raises(QueryTimeout, match=r"no reply on pushlab/bustest/camera/localize within 0\.3 s"):
            bus.query(topics.LOCALIZE, LocalizeRequest(object_id="slow", settle_timeout_s=1.0), timeout_s=0.3)
        wait_for(lambda: any(m.object_id == "box" for m in reply_log), 5, "the served reply on the reply log")
    finally:
        proc.terminate()
        proc.wait(10)


def test_a_request_that_does_not_decode_gets_an_error_reply(hub):
    bus, endpoint = hub
    proc = _peer("serve", endpoint)
    try:
        assert proc.stdout.readline().strip() == "serving"

        def ask_raw():
            replies = list(bus.session.get(topics.LOCALIZE.key(LAB), payload=b'{"object_id": 5}', timeout=1.0))
            return replies or None

        replies = wait_for(ask_raw, 10, "an answer to a malformed request")
        assert replies[0].err is not None
        assert "bad request: not a valid LocalizeRequest: object_id" in replies[0].err.payload.to_string()
        # the server is still fine afterwards
        assert bus.query(topics.LOCALIZE, LocalizeRequest(), timeout_s=2.0).object_id == "box"
    finally:
        proc.terminate()
        proc.wait(10)
