"""The recorder as a real process: SIGKILL leaves a readable file; a restart continues in a new file."""

from __future__ import annotations

import os
import secrets
import signal
import threading
import time

from mcap.reader import NonSeekingReader, make_reader

from lab_config import load_lab_config
from protocols import codec, topics
from protocols.bus import Bus, QueryTimeout
from protocols.mcap_log import ReadReport, read_bus_messages
from protocols.messages import LocalizeRequest, LogEvent, ObjectPose, SE2Pose
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE
from services.runtime.lab_session import SESSION_DIR_ENV, SESSION_ID_ENV
from services.runtime.service_processes import hub_bus, service_process
from tests.helpers import wait_for, write_lab_config


def _recorder(bus, cfg, session_dir):
    """A recorder process of session `s1` in `session_dir`, ready (subscribed)."""
    env = {**os.environ, SESSION_DIR_ENV: str(session_dir), SESSION_ID_ENV: "s1"}
    return service_process(cfg, bus, "recorder", timeout_s=30, env=env)


def test_sigkill_leaves_a_readable_prefix_and_a_restart_writes_a_new_file(lab_dir):
    cfg = write_lab_config(lab_dir, "[services.recorder]\nflush_period_s = 0.2\nchunk_size_bytes = 4096\n")
    lab = load_lab_config(cfg)
    session_dir = lab_dir / "session"
    session_dir.mkdir()
    with hub_bus(lab, "source") as bus, _recorder(bus, cfg, session_dir) as recorder:
        publisher = bus.publisher(topics.EVENT)
        stop = threading.Event()
        sent = []

        def pump():
            seq = 0
            while not stop.is_set() and seq < 100_000:
                publisher.put(LogEvent(service="source", level="info", event="n", fields={"seq": str(seq)}))
                sent.append(time.monotonic())
                seq += 1
                stop.wait(0.002)

        thread = threading.Thread(target=pump)
        thread.start()
        first = session_dir / "s1.000.mcap"
        wait_for(lambda: first.exists() and first.stat().st_size > 20_000, 30, "a few flushed chunks")
        killed_at = time.monotonic()
        os.kill(recorder.pid, signal.SIGKILL)
        recorder.wait(10)
        stop.set()
        thread.join()

    # the plain mcap reader streams the file (it has no footer) up to the cut, where it stops with an error
    plain = []
    cut_error: Exception | None = None
    with open(first, "rb") as stream:
        try:
            for _, channel, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                plain.append((channel.topic, message.data))
        except Exception as exc:  # the cut: EndOfFile or a short read, depending on where it fell
            cut_error = exc
    assert cut_error is not None
    report = ReadReport()
    events = [m for m in read_bus_messages(first, report) if m.key.endswith("/source/event")]
    assert report.ends_early
    seqs = [int(LogEvent.model_validate_json(m.payload).fields["seq"]) for m in events]
    assert len(seqs) > 50
    assert seqs == list(range(len(seqs))), "the readable part is an unbroken prefix of what was sent"
    assert len(seqs) <= len(sent)
    # the README's claim: at most flush_period_s (0.2 s) is lost; 0.1 s more for delivery and the flush timer's turn
    lost = sent[len(seqs) :]
    assert not lost or killed_at - lost[0] <= 0.2 + 0.1, f"lost {killed_at - lost[0]:.2f} s before the kill"
    assert [(t, d) for t, d in plain if t.endswith("/source/event")] == [(m.key, m.payload) for m in events]

    with hub_bus(lab, "source") as bus, _recorder(bus, cfg, session_dir) as recorder:
        publisher = bus.publisher(topics.EVENT)
        publisher.wait_for_subscribers(5)
        for seq in range(30):
            publisher.put(LogEvent(service="source", level="info", event="after", fields={"seq": str(seq)}))
        recorder.send_signal(signal.SIGTERM)
        assert recorder.wait(20) == 0
    second = session_dir / "s1.001.mcap"
    with open(second, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None  # finished cleanly: indexed
        after = [m for _, ch, m in reader.iter_messages() if ch.topic.endswith("/source/event")]
        assert len(after) == 30
        meta = list(reader.iter_metadata())
        assert meta[0].metadata["session_id"] == "s1" and meta[0].metadata["file"] == second.name


PROBE_S = 9.0  # the settle time of the queries that only wait for the queryable to be routable


def _answers(client: Bus, settle_s: float) -> bool:
    try:
        client.query(topics.LOCALIZE, LocalizeRequest(settle_timeout_s=settle_s), timeout_s=0.5)
    except QueryTimeout:
        return False
    return True


def test_served_queries_are_logged_as_request_and_reply_pairs(lab_dir):
    """The README's claim: each answered query is also published on `<key>/request` and `<key>/reply`."""
    cfg = write_lab_config(lab_dir, "[services.recorder]\nflush_period_s = 0.2\n")
    lab = load_lab_config(cfg)
    session_dir = lab_dir / "session"
    session_dir.mkdir()
    answer = ObjectPose(pose=SE2Pose(x_m=0.1, y_m=0.0, yaw_rad=0.5), quality=1.0, settled=True)
    with (
        hub_bus(lab, "camera") as server,
        lab_client(lab, "client", OPERATOR_ROLE).open() as client,
        _recorder(server, cfg, session_dir) as recorder,
    ):
        server.serve(topics.LOCALIZE, lambda request: answer)
        wait_for(lambda: _answers(client, PROBE_S), 10, "the queryable to be known to the client")
        for timeout in (1.0, 2.0, 3.0):
            assert client.query(topics.LOCALIZE, LocalizeRequest(settle_timeout_s=timeout), timeout_s=10) == answer
        recorder.send_signal(signal.SIGTERM)
        assert recorder.wait(20) == 0
    (log,) = session_dir.glob("*.mcap")
    messages = list(read_bus_messages(log))
    requests = [m for m in messages if m.key == topics.LOCALIZE.request_log.key(lab.lab.lab_id)]
    replies = [m for m in messages if m.key == topics.LOCALIZE.reply_log.key(lab.lab.lab_id)]
    asked = [codec.decode(LocalizeRequest, m.payload).settle_timeout_s for m in requests]
    assert [t for t in asked if t != PROBE_S] == [1.0, 2.0, 3.0]
    assert [codec.decode(ObjectPose, m.payload) for m in replies] == [answer] * len(asked)
    assert {m.role for m in requests + replies} == {"message"}, "typed on their declared streams"


def test_a_file_past_max_file_bytes_is_closed_and_the_next_one_goes_on_without_a_gap(lab_dir):
    """Rotation bounds the writer's memory (it keeps every chunk's index until the file ends): each file is
    finished (indexed), and together they hold every message in order."""
    cfg = write_lab_config(lab_dir, "[services.recorder]\nflush_period_s = 0.1\nmax_file_bytes = 1048576\n")
    lab = load_lab_config(cfg)
    session_dir = lab_dir / "session"
    session_dir.mkdir()
    with hub_bus(lab, "source") as bus, _recorder(bus, cfg, session_dir) as recorder:
        publisher = bus.publisher(topics.EVENT)
        publisher.wait_for_subscribers(5)
        for seq in range(3000):  # ~3 MB compressed: three files of 1 MiB and the start of a fourth
            padding = secrets.token_hex(1000)  # 2000 characters that compress to about half (chunks are compressed)
            publisher.put(
                LogEvent(service="source", level="info", event="n", message=padding, fields={"seq": str(seq)})
            )
            if seq % 100 == 0:
                time.sleep(0.15)  # the recorder checks the size at each flush
        time.sleep(0.5)
        recorder.send_signal(signal.SIGTERM)
        assert recorder.wait(120) == 0  # a bound: it drains its queue first (over 20 s with two suites side by side)
    files = sorted(session_dir.glob("s1.*.mcap"))
    assert len(files) >= 3, files
    seqs = []
    for path in files:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None, f"{path.name} was not finished"
            seqs += [
                int(LogEvent.model_validate_json(m.data).fields["seq"])
                for _, ch, m in reader.iter_messages()
                if ch.topic.endswith("/source/event")
            ]
    assert seqs == list(range(3000))
