"""Scheduling niceness for the threads a control link depends on (a watchdog's feeder, the ur_rtde client): on
a busy host they must run when due. Linux applies `setpriority(PRIO_PROCESS, 0, n)` to the calling thread, and
threads it starts afterwards inherit the value."""

from __future__ import annotations

import logging
import os

log = logging.getLogger("pushlab.runtime")


def set_thread_nice(nice: int, what: str) -> bool:
    """Give the calling thread this niceness (lower runs first); False, with a warning naming `what`, where the
    process may not (raising priority needs root or CAP_SYS_NICE)."""
    if nice == os.getpriority(os.PRIO_PROCESS, 0):
        return True
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
        return True
    except PermissionError:
        log.warning("%s keeps its niceness: raising it to %d needs root or CAP_SYS_NICE", what, nice)
        return False
