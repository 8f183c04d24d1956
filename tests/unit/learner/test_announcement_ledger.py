"""A restarted learner announces only the versions its predecessors did not (`announcement_ledger.py`)."""

from __future__ import annotations

import os
from pathlib import Path

from protocols import model_artifact as ma
from protocols.model_shelf import ModelShelf
from services.learner.announcement_ledger import LEDGER_FILE, AnnouncementLedger


def _artifact(models: Path, model_id: str, created_ns: int) -> Path:
    spec = ma.LimitSurfaceSpec(length_m=0.23, width_m=0.162, c_m=0.1, pusher_friction=0.3, steps_count=10)
    manifest = ma.Manifest(
        model_id=model_id, architecture="analytic", kind="limit_surface", created_ns=created_ns, limit_surface=spec,
        data=ma.DataRef(datasets=("d1",), sha256="0" * 64, rows=10),
    )  # fmt: skip
    return ma.write_artifact(models / model_id, manifest, {})


def _announce(models: Path) -> list[str]:
    """What a learner starting on `models` announces in its first scan (the node's loop, without the bus)."""
    ledger = AnnouncementLedger(models)
    said = []
    for model in ModelShelf(models).scan():
        if not ledger.announced(model):
            ledger.record(model)
            said.append(model.manifest.model_id)
    return said


def test_a_restarted_learner_announces_only_what_is_new_and_a_torn_line_is_no_record(tmp_path: Path) -> None:
    models = tmp_path / "models"
    _artifact(models, "analytic-a", 1)
    _artifact(models, "analytic-b", 2)
    assert _announce(models) == ["analytic-a", "analytic-b"]
    assert _announce(models) == [], "a restart announced its predecessor's versions again"
    _artifact(models, "analytic-c", 3)  # written while no learner ran
    assert _announce(models) == ["analytic-c"]

    rewritten = _artifact(models, "analytic-a", 4)  # the same id written again in place: a new version
    manifest = rewritten / ma.MANIFEST_FILE
    os.utime(manifest, ns=(manifest.stat().st_atime_ns, manifest.stat().st_mtime_ns + 10**9))
    assert _announce(models) == ["analytic-a"]

    ledger = models / LEDGER_FILE
    lines = ledger.read_text().splitlines()
    ledger.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:7])  # killed mid-write of the last record
    assert _announce(models) == ["analytic-a"], "a torn record counted as an announcement"
    assert _announce(models) == []
    assert ledger.read_text().splitlines()[-2:][0] == lines[-1][:7], "the torn line stayed a line of its own"


def test_a_ledger_that_cannot_be_written_says_why_and_the_model_is_announced_all_the_same(tmp_path: Path) -> None:
    models = tmp_path / "models"
    _artifact(models, "analytic-a", 1)
    (model,) = ModelShelf(models).scan()
    ledger = AnnouncementLedger(models)
    (models / LEDGER_FILE).mkdir()  # where the file would go: not writable as a file (read-only storage alike)
    assert ledger.first_time(model) and "announced.log" in ledger.unwritable
    gone = _artifact(models, "analytic-b", 2)
    (later,) = ModelShelf(models).scan()[1:]
    (gone / ma.MANIFEST_FILE).unlink()  # its folder went between the scan and the announcement
    assert not AnnouncementLedger(tmp_path / "other").first_time(later)
