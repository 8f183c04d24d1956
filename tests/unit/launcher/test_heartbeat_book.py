"""The launcher's heartbeat book: a hub outage's silence is the bus's, so it restarts every process's clock."""

from __future__ import annotations

from services.launcher.supervisor import HeartbeatBook


def test_excused_silence_starts_every_clock_again_and_a_later_silence_still_counts() -> None:
    book = HeartbeatBook()
    book.record("sim", 11, "ok", now_s=10.0)
    book.record("robot", 12, "starting", now_s=9.0)
    book.excuse_silence(now_s=14.0)  # the hub died at ~10 s and said it was ready again at 14 s
    assert book.last("sim", 11) == 14.0 and book.last("robot", 12) == 14.0
    assert book.is_ready("sim", 11) and not book.is_ready("robot", 12)  # readiness is not excused into being
    assert book.last("camera", 13) is None  # no process appears that never beat
    book.record("sim", 11, "ok", now_s=14.5)
    assert book.last("sim", 11) == 14.5
