"""The launcher's heartbeat book: a hub outage's silence is the bus's, so it restarts every process's clock."""

from __future__ import annotations

from services.runtime.supervisor import HeartbeatBook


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


def test_after_a_hub_outage_each_service_has_its_reconnect_time_for_a_first_beat_then_the_usual_timeout() -> None:
    book = HeartbeatBook()
    book.record("sim", 11, "ok", now_s=10.0)
    book.record("robot", 12, "ok", now_s=10.0)
    book.excuse_silence(now_s=14.0, reconnect_s=15.0)  # the new hub is ready at 14 s
    assert book.hung_for("sim", 11, 2.0, now_s=20.0) is None  # 6 s silent: still reconnecting
    book.record("sim", 11, "ok", now_s=21.0)  # through the new hub: the usual rule from here
    assert book.hung_for("sim", 11, 2.0, now_s=22.5) is None
    assert book.hung_for("sim", 11, 2.0, now_s=23.5) == 2.5
    assert book.hung_for("robot", 12, 2.0, now_s=28.0) is None  # never beat again, but within 15 s of 14 s
    assert book.hung_for("robot", 12, 2.0, now_s=29.5) == 15.5  # hung: killed and restarted


def test_without_an_outage_a_silence_longer_than_the_timeout_is_hung() -> None:
    book = HeartbeatBook()
    book.record("camera", 13, "ok", now_s=5.0)
    assert book.hung_for("camera", 13, 2.0, now_s=6.9) is None
    assert book.hung_for("camera", 13, 2.0, now_s=7.5) == 2.5
    assert book.hung_for("recorder", 14, 2.0, now_s=100.0) is None  # never beat: the start-up rule judges it
