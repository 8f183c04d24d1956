"""The models a learner node knows: the artifact folders under models_dir (a folder counts once its manifest is
written: `write_artifact` writes it last), loaded as predictors, newest announced last. Pure apart from reading
the folders it is pointed at."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from protocols import model_artifact as ma
from protocols.push_predictor import PushPredictor

#: where a learner writes its artifacts unless its block says otherwise (the learner's `models_dir` default)
DEFAULT_MODELS_DIR = "runs/models"


@dataclass(frozen=True)
class ShelvedModel:
    folder: Path
    predictor: PushPredictor

    @property
    def manifest(self) -> ma.Manifest:
        return self.predictor.artifact.manifest


class ModelShelf:
    """`scan()` returns the models that appeared since the last scan (and remembers folders it could not read,
    with why, without retrying them until their manifest changes)."""

    def __init__(self, models_dir: Path, kept_count: int = 32) -> None:
        self.models_dir = models_dir
        self.kept_count = kept_count
        self.models: dict[str, ShelvedModel] = {}
        self.order: list[str] = []
        self.unreadable: dict[Path, str] = {}
        self._seen: dict[Path, float] = {}

    def scan(self) -> list[ShelvedModel]:
        found: list[ShelvedModel] = []
        if not self.models_dir.is_dir():
            return found
        for manifest in sorted(self.models_dir.glob(f"*/{ma.MANIFEST_FILE}"), key=lambda p: p.stat().st_mtime):
            folder = manifest.parent
            mtime = manifest.stat().st_mtime
            if self._seen.get(folder) == mtime:
                continue
            self._seen[folder] = mtime
            try:
                model = ShelvedModel(folder, PushPredictor(ma.load_artifact(folder)))
            except (ma.ArtifactFormatError, ValueError, OSError) as exc:
                self.unreadable[folder] = str(exc)
                continue
            self.unreadable.pop(folder, None)
            self._add(model)
            found.append(model)
        return found

    def _add(self, model: ShelvedModel) -> None:
        model_id = model.manifest.model_id
        if model_id in self.models:
            self.order.remove(model_id)
        self.models[model_id] = model
        self.order.append(model_id)
        while len(self.order) > self.kept_count:
            del self.models[self.order.pop(0)]

    def get(self, model_id: str) -> ShelvedModel:
        """The model of that id, or the newest one for ''; LookupError naming what is known otherwise."""
        if not model_id:
            if not self.order:
                raise LookupError(f"no model in {self.models_dir} yet")
            return self.models[self.order[-1]]
        try:
            return self.models[model_id]
        except KeyError:
            known = ", ".join(self.order[-5:]) or "none"
            raise LookupError(f"no model {model_id!r} (newest known: {known})") from None
