"""Recorder bus wiring: everything under pushlab/<lab_id>/** into one MCAP file per recorder start."""

from __future__ import annotations

import contextlib
import logging
import queue
import time

from protocols import codec, keys, topics
from protocols.bus import Subscription
from protocols.foxglove_view import FoxgloveView
from protocols.mcap_log import SessionLogWriter
from protocols.messages import HostReport
from services.recorder.config import RecorderConfig
from services.recorder.log_files import next_log_path
from services.recorder.transit_book import TransitBook
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.recorder")


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, RecorderConfig)
    inbox: queue.SimpleQueue[tuple[str, bytes, int]] = queue.SimpleQueue()
    transit = TransitBook(node.lab)
    reports_end = f"/{topics.HOST_REPORT.name}"

    def on_message(key: str, payload: bytes) -> None:
        inbox.put((key, payload, time.time_ns()))
        if key.endswith(reports_end) and topics.stream_for_key(key) is topics.HOST_REPORT:
            with contextlib.suppress(codec.CodecError):  # logged as rejected by the writer
                transit.on_host_report(codec.decode(HostReport, payload))

    sub = node.bus.subscribe_raw(keys.lab_pattern(node.lab.lab.lab_id), on_message)
    sim = node.lab.services.get("sim")
    view = FoxgloveView(node.lab.cell, obstacles_on_table=getattr(sim, "obstacles_on_table", True))
    while not node.stop.is_set():  # one file, then the next once it is past max_file_bytes
        _record_one_file(node, config, inbox, view, sub, transit)


def _record_one_file(
    node: ServiceNode,
    config: RecorderConfig,
    inbox: queue.SimpleQueue[tuple[str, bytes, int]],
    view: FoxgloveView,
    sub: Subscription,
    transit: TransitBook,
) -> None:
    path = next_log_path(node.session.directory, node.session.session_id)
    metadata = {"session_id": node.session.session_id, "lab_id": node.lab.lab.lab_id, "file": path.name}
    with open(path, "wb") as stream:
        writer = SessionLogWriter(
            stream, chunk_size_bytes=config.chunk_size_bytes, metadata=metadata, foxglove=view,
            clock_offsets_ns=transit.offsets_ns,
        )  # fmt: skip
        log.info("recording %s into %s", keys.lab_pattern(node.lab.lab.lab_id), path)
        node.ready(path.name)
        next_flush = time.monotonic() + config.flush_period_s
        reported = 0
        while not node.stop.is_set():
            try:
                key, payload, stamp = inbox.get(timeout=min(0.1, config.flush_period_s))
                writer.write(key, payload, stamp)
            except queue.Empty:
                pass
            if time.monotonic() >= next_flush:
                writer.flush()
                next_flush = time.monotonic() + config.flush_period_s
                unwritable = sum(writer.unwritable.values())
                if unwritable > reported:
                    log.warning("%d payloads could not be logged so far; last: %s", unwritable, writer.last_problem)
                    reported = unwritable
                _publish_transit(node, sub, transit)
                node.set_health("ok", _detail(path.name, writer))
                if stream.tell() >= config.max_file_bytes:
                    break
        if node.stop.is_set():
            _drain(inbox, writer, config)
        writer.finish()
    log.info("closed %s: %s", path, _detail(path.name, writer))


def _publish_transit(node: ServiceNode, sub: Subscription, transit: TransitBook) -> None:
    """What never arrived and the clocks corrected by, on the bus (and so in this log), a line when it grew."""
    report = transit.report(sub.gaps)
    line = transit.new_losses_line(report)
    if line:
        log.warning("%s", line)
    node.bus.publish(topics.TRANSIT, report)


def _detail(name: str, writer: SessionLogWriter) -> str:
    return (
        f"{name}: {sum(writer.counts.values())} messages, {sum(writer.rejected.values())} rejected (kept raw), "
        f"{sum(writer.unwritable.values())} unwritable"
    )


def _drain(inbox: queue.SimpleQueue[tuple[str, bytes, int]], writer: SessionLogWriter, config: RecorderConfig) -> None:
    """After the stop signal, keep writing what is still arriving until the bus is quiet for
    `stop_quiet_s` (bounded by `stop_drain_max_s`): the last words of services stopped just before us."""
    deadline = time.monotonic() + config.stop_drain_max_s
    while time.monotonic() < deadline:
        try:
            writer.write(*inbox.get(timeout=config.stop_quiet_s))
        except queue.Empty:
            return
