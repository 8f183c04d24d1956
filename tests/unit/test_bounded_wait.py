"""The one bounded wait returns the condition's value, and ends with an error that names what it waited for at
its deadline, on a stop, or as soon as the wait is hopeless."""

from __future__ import annotations

import itertools
import threading
import time

import pytest

from services.runtime.bounded_wait import wait_until


def test_returns_the_first_truthy_value():
    counter = itertools.count()
    assert wait_until(lambda: next(counter) >= 3 and "ready", 5, "the counter", period_s=0.001) == "ready"


def test_the_deadline_names_what_it_waited_for():
    started = time.monotonic()
    with pytest.raises(TimeoutError, match=r"^the hub: not within 0.05 s$"):
        wait_until(lambda: False, 0.05, "the hub", period_s=0.01)
    assert time.monotonic() - started < 2


def test_a_reason_to_give_up_ends_the_wait_at_once_with_the_callers_error():
    with pytest.raises(RuntimeError, match=r"^the sim service: exited with 1$"):
        wait_until(lambda: False, 60, "the sim service", failed=lambda: "exited with 1", error=RuntimeError)


def test_a_stop_ends_the_wait():
    stop = threading.Event()
    threading.Timer(0.05, stop.set).start()
    with pytest.raises(TimeoutError, match="the lab: stopped"):
        wait_until(lambda: False, 60, "the lab", stop=stop)
