"""Recorder bus wiring: everything under pushlab/<lab_id>/** into one MCAP file per recorder start."""

from __future__ import annotations

import logging
import queue
import time

from protocols import keys
from protocols.foxglove_view import FoxgloveView
from protocols.mcap_log import SessionLogWriter
from services.recorder.config import RecorderConfig
from services.recorder.log_files import next_log_path
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.recorder")


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, RecorderConfig)
    inbox: queue.SimpleQueue[tuple[str, bytes, int]] = queue.SimpleQueue()
    node.bus.subscribe_raw(
        keys.lab_pattern(node.lab.lab.lab_id), lambda key, payload: inbox.put((key, payload, time.time_ns()))
    )
    sim = node.lab.services.get("sim")
    view = FoxgloveView(node.lab.cell, obstacles_on_table=getattr(sim, "obstacles_on_table", True))
    while not node.stop.is_set():  # one file, then the next once it is past max_file_bytes
        _record_one_file(node, config, inbox, view)


def _record_one_file(
    node: ServiceNode, config: RecorderConfig, inbox: queue.SimpleQueue[tuple[str, bytes, int]], view: FoxgloveView
) -> None:
    path = next_log_path(node.session.directory, node.session.session_id)
    metadata = {"session_id": node.session.session_id, "lab_id": node.lab.lab.lab_id, "file": path.name}
    with open(path, "wb") as stream:
        writer = SessionLogWriter(stream, chunk_size_bytes=config.chunk_size_bytes, metadata=metadata, foxglove=view)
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
                node.set_health("ok", _detail(path.name, writer))
                if stream.tell() >= config.max_file_bytes:
                    break
        if node.stop.is_set():
            _drain(inbox, writer, config)
        writer.finish()
    log.info("closed %s: %s", path, _detail(path.name, writer))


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
