"""One supervised OS process: started in its own process group, output pumped into log files."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

from services.runtime.python_process import start_python


class ChildProcess:
    def __init__(
        self,
        name: str,
        command: list[str],
        env: dict[str, str],
        log_path: Path,
        on_line: Callable[[str, str], None],
    ) -> None:
        self.name = name
        self.command = command  # `python -m` module and its arguments
        self.env = env
        self.log_path = log_path
        self.on_line = on_line
        self.proc: subprocess.Popen[bytes] | None = None
        self.started_at_s = 0.0
        self._pump: threading.Thread | None = None

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.proc = start_python(
            *self.command,
            env={**os.environ, **self.env, "PYTHONUNBUFFERED": "1"},
            stdout=subprocess.PIPE,
            new_session=True,  # Ctrl-C reaches the launcher only; it stops children in order
            with_parent=True,  # SIGTERM if the launcher dies, even by SIGKILL
        )
        self.started_at_s = time.monotonic()
        self._pump = threading.Thread(target=self._pump_output, args=(self.proc,), daemon=True)
        self._pump.start()

    def exit_code(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def signal(self, signum: int) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signum)

    def stop(self, timeout_s: float) -> int | None:
        """SIGTERM, wait up to `timeout_s`, then SIGKILL; returns the exit code."""
        if self.proc is None:
            return None
        self.signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.proc.wait(timeout=timeout_s)
        self.join_output()
        return self.proc.returncode

    def join_output(self) -> None:
        if self._pump is not None:
            self._pump.join(timeout=2.0)

    def _pump_output(self, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stdout is not None
        with open(self.log_path, "ab") as log_file:
            for raw in proc.stdout:
                log_file.write(raw)
                log_file.flush()
                self.on_line(self.name, raw.decode(errors="replace").rstrip("\n"))
