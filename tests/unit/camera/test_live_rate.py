"""Between localisations the camera takes frames at its live rate at most; frames while localising all count."""

from services.camera.live_rate import LiveRate


def test_frames_closer_than_a_period_are_skipped_and_counted():
    live = LiveRate(period_s=0.1)
    taken = [t for t in (0.0, 0.03, 0.09, 0.10, 0.15, 0.26) if live.take(t)]
    assert taken == [0.0, 0.10, 0.26]
    assert (live.taken, live.skipped) == (3, 3)


def test_forced_frames_count_as_taken_without_moving_the_rate():
    live = LiveRate(period_s=0.1)
    assert live.take(0.0)
    live.count_forced()
    assert not live.take(0.05) and live.take(0.1)
    assert (live.taken, live.skipped) == (3, 1)
