"""Which model versions a learner has announced on `learner/model`, kept beside the artifacts in models_dir
(`announced.log`, one line per version, appended and synced before the announcement goes out), so a learner that
restarts (kill -9, a crash, a new session on the same folder) announces only what its predecessors did not: a
version is announced once, and a planner following the announcements is never switched back to an older one.
A version is its model id and its manifest's modification time (an artifact rewritten in place is a new version).
A torn last line (the process killed mid-write) is no record: that version is announced again, never lost."""

from __future__ import annotations

import os
from pathlib import Path

from protocols import model_artifact as ma
from protocols.model_shelf import ShelvedModel

LEDGER_FILE = "announced.log"


def version_key(model: ShelvedModel) -> str:
    """`model_id mtime_ns` of the artifact's manifest: what one announcement stands for."""
    mtime_ns = (model.folder / ma.MANIFEST_FILE).stat().st_mtime_ns
    return f"{model.manifest.model_id} {mtime_ns}"


class AnnouncementLedger:
    def __init__(self, models_dir: Path) -> None:
        self.path = models_dir / LEDGER_FILE
        self.keys: set[str] = set()
        self.unwritable = ""  # why the last record could not be written (a read-only shared folder), if so
        if self.path.is_file():
            text = self.path.read_text(encoding="utf-8", errors="replace")
            whole = text if text.endswith("\n") else text.rsplit("\n", 1)[0] if "\n" in text else ""
            self.keys = {line for line in whole.splitlines() if line.strip()}

    def announced(self, model: ShelvedModel) -> bool:
        """Whether this version was announced before (by this learner or one before it on this folder)."""
        return version_key(model) in self.keys

    def first_time(self, model: ShelvedModel) -> bool:
        """Whether to announce `model` now, recording it if so: not when it was announced before or its folder
        went away since the scan; a ledger that cannot be written (read-only shared storage) keeps the reason in
        `unwritable` and the model is announced all the same (a restart may announce it again)."""
        try:
            if self.announced(model):
                return False
        except OSError:
            return False
        try:
            self.record(model)
        except OSError as exc:
            self.unwritable = f"{self.path}: {exc}"
        return True

    def record(self, model: ShelvedModel) -> None:
        """Mark the version announced; on disk (synced) when this returns."""
        key = version_key(model)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a", encoding="utf-8") as f:
            if f.tell() and not self._ends_with_newline():
                f.write("\n")  # a torn line left by a killed predecessor stays a line of its own
            f.write(key + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.keys.add(key)

    def _ends_with_newline(self) -> bool:
        with self.path.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b"\n"
