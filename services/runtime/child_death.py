"""Children that must not outlive the process that started them (a launcher's services, the robot's ur_rtde
worker), even when it dies by SIGKILL."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """For `subprocess.Popen(preexec_fn=...)`: runs in the child before exec and asks Linux to SIGTERM it when the
    parent dies. (Linux ties this to the thread that forked: keep the starting thread alive as long as the child.)"""
    parent = os.getppid()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the parent died before the request was made: no signal will ever come
        os._exit(1)
