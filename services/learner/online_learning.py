"""Learning while the lab explores (issue 26; thesis 6: learning "could be performed online"): train the configured
model again on the dataset the explorer is writing whenever enough new pushes have come (`[online] every_count`)
or enough time has passed with some (`every_s`), and keep a version only when it is better.

- Data: the dataset's Parquet parts and journals as `protocols.push_dataset` reads them (a torn journal line is
  never a row). Each push's part (training, validation, test) is fixed by a hash of its id
  (`features.split_by_id`): a test push stays a test push however the dataset grows.
- Warm start (`[online] warm_start`): a model with networks (ensemble, N1, N2) starts from the announced
  version's networks, in its normalisation, and trains `warm_epochs_ratio` of the protocol's epochs; the
  announced one was trained on a subset of today's training pushes (the split by id), never on a validation or
  test push. The rest are fitted from scratch each time.
- Judging: a new version and the announced one are both evaluated on today's validation pushes; the new one is
  written into `models_dir` (where the node's shelf announces it) only when it is better, unless `replace_worse`.
  Its test error is reported, never used to choose.
- Resuming: a learner started again finds the newest online version in `models_dir` (its manifest's
  `online_pushes` metric) and goes on from there: it is not trained or announced again.
- Every version, kept or not, is one `LearningProgress`: the learning curve, with the mean predicted spread on a
  fixed set of protocol pushes for a model with uncertainty.
- Stopping (thesis 6: learning "could be ... even stopped"): a version improves only when it beats the announced
  one by more than `stop_margin_se` standard errors of its own validation error (the noise of that number); after
  `stop_after_versions_count` versions in a row that do not, the progress says `learning_stopped` (an explorer with
  `stop_when_learned` ends there). The count starts again with a restarted learner.
No bus here: `node.py` calls `due` and `train_version` and publishes what comes back."""

from __future__ import annotations

import os
import time
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocols import model_artifact as ma
from protocols import push_dataset
from protocols.messages import LearningProgress
from protocols.model_uncertainty import se2_spreads
from protocols.push_geometry import Footprint, sample_protocol_push, thesis_inputs
from protocols.push_predictor import PushPredictor
from protocols.se2 import se2_distance_arrays
from services.learner.config import LearnerConfig
from services.learner.evaluation import evaluate
from services.learner.model_runs import WARM_START_KINDS, save_model, train_model
from services.learner.training import TrainedModel
from services.learner.training_data import TrainingData, load_training_data

#: the manifest metric that marks an online version and says how many pushes the dataset held for it
ONLINE_PUSHES = "online_pushes"


@dataclass(frozen=True)
class OnlineVersion:
    progress: LearningProgress
    folder: Path | None  # the artifact written; None: kept back


def probe_inputs(footprint: Footprint, protocol: int, count: int, seed: int) -> np.ndarray:
    """(count, 5) thesis inputs of fixed protocol pushes: the same every version, so their spread is a curve."""
    rng = np.random.default_rng([seed, 26])
    return thesis_inputs([sample_protocol_push(rng, footprint, protocol) for _ in range(count)])


def mean_spread_m(predictor: PushPredictor, inputs: np.ndarray, rotation_weight: float) -> float | None:
    """The mean predicted SE(2) spread (1 sigma: translation's sqrt(var x + var y) + w sigma yaw) of `inputs`;
    None for a model without uncertainty."""
    if predictor.artifact.manifest.uncertainty is None:
        return None
    _, cov = predictor.predict_distribution(inputs)
    return float(se2_spreads(cov, rotation_weight).mean())


def worker_init(nice_increment: int, idle: bool = True) -> None:
    """The training process: with `idle`, it runs only on a core nothing else wants (Linux SCHED_IDLE; where
    that is refused, or without `idle`, nice +`nice_increment`), so the lab's pushes come first; one torch
    thread; and it ends with the learner (a learner killed -9 leaves no trainer behind to write a version nobody
    asked for)."""
    import torch

    from services.runtime.child_death import die_with_parent

    die_with_parent()
    try:
        if not idle:
            raise OSError("idle priority off")
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(nice_increment)
    torch.set_num_threads(1)


class OnlineLearner:
    def __init__(self, cfg: LearnerConfig, dataset: Path, models_dir: Path) -> None:
        self.cfg, self.online = cfg, cfg.online
        self.dataset, self.models_dir = dataset, models_dir
        self.best: PushPredictor | None = None
        self.best_folder: Path | None = None
        self.last_count: int | None = None  # pushes the last version (kept or not) was trained on
        self.stale = 0  # versions in a row that did not beat the announced one by more than the noise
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
                self.best, self.best_folder = PushPredictor(artifact), manifest.parent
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

    def train_version(self, now_s: float, executor: Executor | None = None) -> OnlineVersion:
        """Train on the dataset as it is, judge, keep or not (`train_one`; in `executor`'s process when given:
        the node's own threads keep answering predictions). Raises FeatureError / DatasetFormatError on data that
        cannot be trained on (too few pushes, a corrupt part), naming it."""
        args = (self.cfg, self.dataset, self.models_dir, self.best_folder, self.stale)
        version, self.stale = executor.submit(train_one, *args).result() if executor else train_one(*args)
        if version.folder is not None:
            self.best, self.best_folder = PushPredictor(ma.load_artifact(version.folder)), version.folder
        self.last_count, self.last_s = version.progress.pushes_seen, now_s
        return version


def train_one(
    cfg: LearnerConfig, dataset: Path, models_dir: Path, best_folder: Path | None, stale: int
) -> tuple[OnlineVersion, int]:
    """One version on `dataset` as it is now, judged against the announced one (`best_folder`) on the same
    validation pushes and written into `models_dir` when kept; with the count of versions in a row without a
    real improvement, `stale` before it."""
    online = cfg.online
    best_model = PushPredictor(ma.load_artifact(best_folder)) if best_folder is not None else None
    started = time.monotonic()
    w = cfg.rotation_weight_m_per_rad
    data = load_training_data([dataset], cfg, filtered=False, stable_split=True)
    pushes = data.ref.rows
    trained, warm = _train(cfg, data, best_model)
    predictor = PushPredictor(trained.artifact)
    s = data.split
    per_push = se2_distance_arrays(predictor.predict(s.validation.x), s.validation.y, w)
    validation = float(per_push.mean())
    noise = float(per_push.std(ddof=1) / np.sqrt(len(per_push))) if len(per_push) > 1 else 0.0
    test = evaluate(predictor, s.test, w).se2_m
    best = evaluate(best_model, s.validation, w).se2_m if best_model is not None else None
    # learning has stopped (thesis 6) when no version beats the announced one by more than the noise of the
    # validation error itself (its standard error, times the margin) for stop_after_versions_count in a row
    improved = best is None or best - validation > online.stop_margin_se * noise
    stale = 0 if improved else stale + 1
    stop_after = online.stop_after_versions_count
    model_id = trained.artifact.manifest.model_id
    if best is None:
        accepted, reason = True, "the first version"
    elif validation < best:
        accepted, reason = True, f"better on these validation pushes ({validation:.4f} < {best:.4f} m)"
    elif online.replace_worse:
        accepted, reason = True, f"worse ({validation:.4f} >= {best:.4f} m), kept as replace_worse says"
    else:
        accepted, reason = (
            False,
            f"kept back: not better on these validation pushes ({validation:.4f} >= {best:.4f} m)",
        )
    if warm:
        reason = f"{reason}; {warm}"
    folder = None
    if accepted:
        metrics = {"validation_se2_m": validation, "test_se2_m": test, ONLINE_PUSHES: float(pushes)}
        folder = save_model(trained, models_dir, metrics)
    card = push_dataset.read_card(dataset)
    probe = probe_inputs(data.footprint, card.protocol, online.probe_count, cfg.seed)
    progress = LearningProgress(
        model_id=model_id,
        architecture=online.model,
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
        validation_noise_m=noise,
        stale_count=stale,
        learning_stopped=stop_after > 0 and stale >= stop_after,
        warm_start_from=trained.artifact.manifest.training.get("warm_start_from", "")[:200],
    )
    return OnlineVersion(progress, folder), stale


def _train(cfg: LearnerConfig, data: TrainingData, announced: PushPredictor | None) -> tuple[TrainedModel, str]:
    """The version: warm-started from the announced model where `[online] warm_start` says so and its kind has
    networks, else from scratch; with what a warm start that could not be made says (or "")."""
    online = cfg.online
    if announced is None or not online.warm_start or online.model not in WARM_START_KINDS:
        return train_model(online.model, data, cfg, cfg.seed), ""
    epochs = max(1, round(online.warm_epochs_ratio * cfg.protocol.epochs_count))
    protocol = cfg.protocol.model_copy(update={"epochs_count": epochs})
    try:
        return train_model(online.model, data, cfg, cfg.seed, init=announced.artifact, protocol=protocol), ""
    except ValueError as exc:  # another kind or shape announced (the config changed): this one from scratch
        return train_model(online.model, data, cfg, cfg.seed), f"trained from scratch: {exc}"
