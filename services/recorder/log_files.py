"""Names of a session's MCAP files: `<session_id>.<index>.mcap`, a new index per recorder start."""

from __future__ import annotations

import re
from pathlib import Path


def log_path(directory: Path, session_id: str, index: int) -> Path:
    return directory / f"{session_id}.{index:03d}.mcap"


def next_log_path(directory: Path, session_id: str) -> Path:
    """The first unused index: a recorder restarted in the same session continues in a new file."""
    pattern = re.compile(rf"^{re.escape(session_id)}\.(\d+)\.mcap$")
    used = [int(m.group(1)) for p in directory.glob("*.mcap") if (m := pattern.match(p.name))]
    return log_path(directory, session_id, max(used, default=-1) + 1)
