"""SIGINT / SIGTERM as a `threading.Event`, without the deadlock of `signal.signal(s, lambda *_: stop.set())`.

Python runs a signal handler in the main thread between two bytecodes, possibly while that thread holds the
Event's lock (inside `stop.wait()`, or inside a first handler's `stop.set()` when a second signal follows, as a
parent-death SIGTERM does right after a launcher's own): `Event.set` in the handler then waits for a lock its own
thread holds, forever (seen with py-spy in the hub and the recorder). Here the handler only writes the signal's
number into a pipe (no lock); a relay thread reads it and sets the Event."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def stop_on_signals(
    stop: threading.Event,
    signals: tuple[signal.Signals, ...] = STOP_SIGNALS,
    on_signal: Callable[[int], None] = lambda signum: None,
) -> Callable[[], None]:
    """From now on `signals` set `stop` (after `on_signal(signum)`, on the relay thread); returns the function
    that puts the previous handlers back. Call from the main thread."""
    read_fd, write_fd = os.pipe()

    def relay() -> None:
        while data := os.read(read_fd, 1):
            on_signal(data[0])
            stop.set()
        os.close(read_fd)

    def handler(signum: int, frame: object) -> None:
        with contextlib.suppress(OSError):  # a full pipe: the Event is set already
            os.write(write_fd, bytes([signum]))

    threading.Thread(target=relay, name="stop-signals", daemon=True).start()
    previous = {s: signal.signal(s, handler) for s in signals}

    def restore() -> None:
        for s, old in previous.items():
            signal.signal(s, old)
        os.close(write_fd)  # the relay reads end-of-file and ends

    return restore
