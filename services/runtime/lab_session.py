"""A lab session: one id, one folder under runs_dir holding its logs and MCAP files."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from lab_config import LabConfig

SESSION_DIR_ENV = "PUSHLAB_SESSION_DIR"
SESSION_ID_ENV = "PUSHLAB_SESSION_ID"


@dataclass(frozen=True)
class LabSession:
    session_id: str
    directory: Path

    @property
    def logs_dir(self) -> Path:
        return self.directory / "logs"

    def env(self) -> dict[str, str]:
        """Environment entries that hand this session to a child process."""
        return {SESSION_ID_ENV: self.session_id, SESSION_DIR_ENV: str(self.directory)}


def new_session(lab: LabConfig, *, now_s: float | None = None) -> LabSession:
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now_s))
    session_id = f"{lab.lab.lab_id}-{stamp}-{os.getpid()}"
    directory = Path(lab.lab.runs_dir) / session_id
    directory.mkdir(parents=True, exist_ok=True)
    return LabSession(session_id, directory)


def current_session(lab: LabConfig) -> LabSession:
    """The session handed down by the launcher, or a new one for a service started by hand."""
    directory = os.environ.get(SESSION_DIR_ENV)
    session_id = os.environ.get(SESSION_ID_ENV)
    if directory and session_id:
        Path(directory).mkdir(parents=True, exist_ok=True)
        return LabSession(session_id, Path(directory))
    return new_session(lab)
