"""The one bounded wait: poll a condition until it holds, a deadline passes, a stop is asked for, or something
says the wait is hopeless (a child that died). Every wait in pushlab has a bound and says what it waited for."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def wait_until(
    ready: Callable[[], T],
    timeout_s: float,
    what: str,
    *,
    period_s: float = 0.05,
    stop: threading.Event | None = None,
    failed: Callable[[], str | None] | None = None,
    error: type[Exception] = TimeoutError,
) -> T:
    """`ready()`'s first truthy value. Raises `error` naming `what`: "<what>: not within <timeout_s> s" at the
    deadline, "<what>: stopped" once `stop` is set, "<what>: <reason>" as soon as `failed()` gives a reason."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = ready()
        if value:
            return value
        reason = failed() if failed is not None else None
        if reason:
            raise error(f"{what}: {reason}")
        if stop is not None and stop.is_set():
            raise error(f"{what}: stopped")
        if time.monotonic() >= deadline:
            raise error(f"{what}: not within {timeout_s:g} s")
        if stop is not None:
            stop.wait(period_s)
        else:
            time.sleep(period_s)
