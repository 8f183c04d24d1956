"""Learning while the lab explores (issue 26; thesis 6: learning "could be performed online"): train the configured
model again on the dataset the explorer is writing whenever enough new pushes have come (`[online] every_count`)
or enough time has passed with some (`every_s`), and keep a version only when it is better.

- Data: the dataset's Parquet parts and journals as `protocols.push_dataset` reads them (a torn journal line is
  never a row). Each push's part (training, validation, test) is fixed by a hash of its id
  (`features.split_by_id`): a test push stays a test push however the dataset grows.
- Judging: a new version and the announced one are both evaluated on today's validation pushes; the new one is
  written into `models_dir` (where the node's shelf announces it) only when it is better, unless `replace_worse`.
  Its test error is reported, never used to choose.
- Resuming: a learner started again finds the newest online version in `models_dir` (its manifest's
  `online_pushes` metric) and goes on from there: it is not trained or announced again.
- Every version, kept or not, is one `LearningProgress`: the learning curve, with the mean predicted spread on a
  fixed set of protocol pushes for a model with uncertainty.
No bus here: `node.py` calls `due` and `train_version` and publishes what comes back."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocols import model_artifact as ma
from protocols import push_dataset
from protocols.messages import LearningProgress
from protocols.push_geometry import Footprint, sample_protocol_push
from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig
from services.learner.evaluation import evaluate
from services.learner.model_runs import save_model, train_model
from services.learner.training_data import load_training_data

#: the manifest metric that marks an online version and says how many pushes the dataset held for it
ONLINE_PUSHES = "online_pushes"


@dataclass(frozen=True)
class OnlineVersion:
    progress: LearningProgress
    folder: Path | None  # the artifact written; None: kept back


def probe_inputs(footprint: Footprint, protocol: int, count: int, seed: int) -> np.ndarray:
    """(count, 5) thesis inputs of fixed protocol pushes: the same every version, so their spread is a curve."""
    rng = np.random.default_rng([seed, 26])
    pushes = [sample_protocol_push(rng, footprint, protocol) for _ in range(count)]
    return np.array(
        [(p.approach_x_m, p.approach_y_m, p.approach_normal_rad, p.push_angle_rad, p.distance_m) for p in pushes]
    )


def mean_spread_m(predictor: PushPredictor, inputs: np.ndarray, rotation_weight: float) -> float | None:
    """The mean predicted SE(2) spread (1 sigma: translation's sqrt(var x + var y) + w sigma yaw) of `inputs`;
    None for a model without uncertainty."""
    if predictor.artifact.manifest.uncertainty is None:
        return None
    _, cov = predictor.predict_distribution(inputs)
    spread = np.sqrt(cov[:, 0, 0] + cov[:, 1, 1]) + rotation_weight * np.sqrt(cov[:, 2, 2])
    return float(spread.mean())


class OnlineLearner:
    def __init__(self, cfg: LearnerConfig, dataset: Path, models_dir: Path) -> None:
        self.cfg, self.online = cfg, cfg.online
        self.dataset, self.models_dir = dataset, models_dir
        self.best: PushPredictor | None = None
        self.last_count: int | None = None  # pushes the last version (kept or not) was trained on
        self.last_s = 0.0
        self._resume()

    def _resume(self) -> None:
        newest: tuple[int, Path] | None = None
        for manifest in self.models_dir.glob(f"*/{ma.MANIFEST_FILE}") if self.models_dir.is_dir() else ():
            try:
                artifact = ma.load_artifact(manifest.parent)
            except (ma.ArtifactFormatError, ValueError, OSError):
                continue  # the shelf reports it
            m = artifact.manifest
            pushes = m.metrics.get(ONLINE_PUSHES)
            if pushes is None or not m.model_id.startswith(f"{self.online.model}-"):
                continue
            if newest is None or pushes > newest[0]:
                newest = (int(pushes), manifest.parent)
                self.best = PushPredictor(artifact)
        if newest is not None:
            self.last_count = newest[0]

    def due(self, pushes: int, now_s: float) -> bool:
        """Whether `pushes` in the dataset call for a new version now."""
        if pushes < self.online.first_after_count:
            return False
        if self.last_count is None:
            return True
        new = pushes - self.last_count
        return new >= self.online.every_count or (new > 0 and now_s - self.last_s >= self.online.every_s)

    def train_version(self, now_s: float) -> OnlineVersion:
        """Train on the dataset as it is, judge, keep or not. Raises FeatureError / DatasetFormatError on data
        that cannot be trained on (too few pushes, a corrupt part), naming it."""
        started = time.monotonic()
        w = self.cfg.rotation_weight_m_per_rad
        data = load_training_data([self.dataset], self.cfg, filtered=False, stable_split=True)
        pushes = data.ref.rows
        trained = train_model(self.online.model, data, self.cfg, self.cfg.seed)
        predictor = PushPredictor(trained.artifact)
        s = data.split
        validation = evaluate(predictor, s.validation, w).se2_m
        test = evaluate(predictor, s.test, w).se2_m
        best = evaluate(self.best, s.validation, w).se2_m if self.best is not None else None
        model_id = trained.artifact.manifest.model_id
        if best is None:
            accepted, reason = True, "the first version"
        elif validation < best:
            accepted, reason = True, f"better on these validation pushes ({validation:.4f} < {best:.4f} m)"
        elif self.online.replace_worse:
            accepted, reason = True, f"worse ({validation:.4f} >= {best:.4f} m), kept as replace_worse says"
        else:
            accepted, reason = (
                False,
                f"kept back: not better on these validation pushes ({validation:.4f} >= {best:.4f} m)",
            )
        folder = None
        if accepted:
            metrics = {"validation_se2_m": validation, "test_se2_m": test, ONLINE_PUSHES: float(pushes)}
            folder = save_model(trained, self.models_dir, metrics)
            self.best = PushPredictor(ma.load_artifact(folder))
        self.last_count, self.last_s = pushes, now_s
        card = push_dataset.read_card(self.dataset)
        probe = probe_inputs(data.footprint, card.protocol, self.online.probe_count, self.cfg.seed)
        progress = LearningProgress(
            model_id=model_id,
            architecture=self.online.model,
            pushes_seen=pushes,
            train_count=len(s.train),
            validation_count=len(s.validation),
            test_count=len(s.test),
            validation_se2_m=validation,
            test_se2_m=test,
            best_validation_se2_m=validation if accepted or best is None else best,
            probe_spread_m=mean_spread_m(predictor, probe, w),
            accepted=accepted,
            reason=reason[:300],
            training_s=time.monotonic() - started,
        )
        return OnlineVersion(progress, folder)
