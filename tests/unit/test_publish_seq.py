"""Publisher numbers: a subscriber counts what never arrived per key and publisher, and tells a restarted or
reordering publisher apart from a loss."""

from __future__ import annotations

from protocols.publish_seq import SIZE_BYTES, GapCounter, Numbering, read_stamp, stamp


def test_numbers_run_per_key_and_round_trip():
    numbering = Numbering(publisher_id=7)
    assert [read_stamp(numbering.next_stamp("a")) for _ in range(3)] == [(7, 0), (7, 1), (7, 2)]
    assert read_stamp(numbering.next_stamp("b")) == (7, 0)
    assert len(stamp(1, 2)) == SIZE_BYTES
    assert read_stamp(None) is None and read_stamp(b"not ours") is None  # replayed logs, foreign tools


def test_a_gap_is_counted_once_per_missing_message_and_per_key():
    gaps = GapCounter()
    assert gaps.observe("k", stamp(1, 5)) == 0  # what it sent before we listened is not ours
    assert gaps.observe("k", stamp(1, 6)) == 0
    assert gaps.observe("k", stamp(1, 10)) == 3
    assert gaps.observe("j", stamp(1, 0)) == 0
    assert gaps.observe("j", stamp(1, 2)) == 1
    assert gaps.lost_by_key() == {"k": 3, "j": 1} and gaps.totals() == (4, 0)


def test_a_restarted_publisher_is_a_new_one_and_a_number_going_back_is_no_loss():
    gaps = GapCounter()
    gaps.observe("k", stamp(1, 3))
    assert gaps.observe("k", stamp(2, 0)) == 0  # a new process: its own count
    assert gaps.observe("k", stamp(1, 2)) == 0
    assert gaps.observe("k", stamp(1, 4)) == 0  # the late one did not move the mark back
    assert gaps.totals() == (0, 1)
    assert gaps.observe("k", None) == 0 and gaps.received["k"] == 5
