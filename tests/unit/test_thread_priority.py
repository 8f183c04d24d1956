"""set_thread_nice acts on the calling thread only (Linux), and says so where it may not raise priority."""

from __future__ import annotations

import logging
import os
import threading
from unittest import mock

from services.runtime.thread_priority import set_thread_nice


def test_the_calling_thread_gets_the_niceness_and_the_others_keep_theirs():
    before = os.getpriority(os.PRIO_PROCESS, 0)
    seen: list[int] = []

    def lowered() -> None:
        assert set_thread_nice(min(before + 1, 19), "a test thread")  # lowering one's priority is always allowed
        seen.append(os.getpriority(os.PRIO_PROCESS, 0))

    t = threading.Thread(target=lowered)
    t.start()
    t.join(10)
    assert seen == [min(before + 1, 19)] and os.getpriority(os.PRIO_PROCESS, 0) == before


def test_without_the_right_it_warns_and_goes_on(caplog):
    with mock.patch("os.setpriority", side_effect=PermissionError), caplog.at_level(logging.WARNING):
        assert not set_thread_nice(os.getpriority(os.PRIO_PROCESS, 0) - 1, "the worker")
    assert "the worker keeps its niceness" in caplog.text
