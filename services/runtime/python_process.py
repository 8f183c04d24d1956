"""The one way pushlab starts a Python child (`python -m <module> ...` of this interpreter):
services under a launcher, the robot's ur_rtde worker, search workers, bench peers, labs that tests and benches
run. A child dies with the thread that started it (Linux's parent-death signal, `child_death.py`) unless told
otherwise, and `python_process` always stops and reaps it, also when the code using it fails."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from services.runtime.child_death import die_with_parent

REPO = Path(__file__).resolve().parents[2]
#: SIGTERM grace before SIGKILL when a child is stopped
STOP_TIMEOUT_S = 15.0

Output = int | IO[Any] | None


def python_command(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def start_python(
    module: str,
    *args: str,
    cwd: Path | None = None,
    env: Mapping[str, str] | None = None,
    stdin: Output = subprocess.DEVNULL,
    stdout: Output = subprocess.DEVNULL,
    stderr: Output = subprocess.STDOUT,
    text: bool = False,
    new_session: bool = False,
    pass_fds: Sequence[int] = (),
    with_parent: bool = True,
) -> subprocess.Popen:
    """Start `python -m module args...` (in `cwd`, else this process's working directory). `env` replaces the
    environment (None: inherit); `new_session`: its own process group (Ctrl-C reaches only the parent);
    `with_parent`: SIGTERM when the starting thread dies (keep that thread alive as long as the child)."""
    return subprocess.Popen(
        python_command(module, *args),
        cwd=cwd,
        env=None if env is None else dict(env),
        stdin=stdin,
        stdout=stdout,
        stderr=stderr,
        text=text,
        start_new_session=new_session,
        pass_fds=tuple(pass_fds),
        preexec_fn=die_with_parent if with_parent else None,
    )


def stop_process(proc: subprocess.Popen, timeout_s: float = STOP_TIMEOUT_S, signum: int = signal.SIGTERM) -> int:
    """`signum` (SIGTERM; a launcher also takes SIGINT, as from Ctrl-C), then SIGKILL if it does not exit within
    `timeout_s`; reaped either way. Its exit code."""
    if proc.poll() is None:
        proc.send_signal(signum)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return int(proc.returncode)


@contextlib.contextmanager
def python_process(
    module: str, *args: str, stop_timeout_s: float = STOP_TIMEOUT_S, stop_signal: int = signal.SIGTERM, **kw: Any
) -> Iterator[subprocess.Popen]:
    """`start_python(...)` for the `with` block; stopped (`stop_process`) and reaped when it ends, however it
    ends."""
    proc = start_python(module, *args, **kw)
    try:
        yield proc
    finally:
        stop_process(proc, stop_timeout_s, stop_signal)
