"""Learner bus wiring: announce each model artifact that appears under models_dir (written by `pushlab train` or
`pushlab search`, here or on shared storage) once, a restarted learner included (`announcement_ledger.py`), and
answer prediction queries with any model there. With `[online] dataset_dir`, also train versions on that
growing dataset in a background thread (`online_learning.py`) and publish each on `learner/progress`; the kept
ones land in models_dir and are announced like any other."""

from __future__ import annotations

import logging
import multiprocessing
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from protocols import push_dataset, topics
from protocols.messages import ModelAnnouncement, PredictReply, PredictRequest
from protocols.messages.model import Covariance
from protocols.model_artifact import pose_inputs
from protocols.model_shelf import ModelShelf, ShelvedModel
from services.learner.announcement_ledger import AnnouncementLedger
from services.learner.config import LearnerConfig
from services.learner.features import FeatureError
from services.runtime.service_node import ServiceNode

if TYPE_CHECKING:
    from services.learner.online_learning import OnlineLearner

log = logging.getLogger("pushlab.learner")


def announcement(model: ShelvedModel) -> ModelAnnouncement:
    m = model.manifest
    loss = m.metrics.get("test_se2_m", m.metrics.get("validation_se2_m", 0.0))
    return ModelAnnouncement(
        model_id=m.model_id,
        architecture=m.architecture,
        artifact_path=str(model.folder.resolve()),
        datasets=m.data.datasets,
        validation_loss_se2=max(0.0, float(loss)),
    )


def predict(shelf: ModelShelf, request: PredictRequest) -> PredictReply:
    """Means, and covariances when asked for (UncertaintyError, naming the model, for one that has none). A model
    that takes the box's pose gets the request's box_poses as its last inputs (refused, naming it, without them)."""
    model = shelf.get(request.model_id)
    pushes = np.array(request.pushes, dtype=float)
    if model.predictor.takes_pose:
        if not request.box_poses:
            raise ValueError(f"model {model.manifest.model_id} takes the box's pose: give box_poses, one per push")
        pushes = np.column_stack([pushes, pose_inputs(np.array(request.box_poses, dtype=float))])
    covariances: tuple[Covariance, ...] = ()
    if request.with_covariance:
        transforms, cov = model.predictor.predict_distribution(pushes)
        covariances = tuple(tuple(float(v) for v in c.reshape(9)) for c in cov)  # type: ignore[misc]
    else:
        transforms = model.predictor.predict(pushes)
    return PredictReply(
        model_id=model.manifest.model_id,
        transforms=tuple((float(a), float(b), float(c)) for a, b, c in transforms),
        covariances=covariances,
        tail_dof=model.predictor.tail_dof if request.with_covariance else None,
    )


def dataset_size(folder: Path) -> int:
    """Samples the dataset holds now (0 before the explorer has made it)."""
    if not (folder / push_dataset.CARD_FILE).exists():
        return 0
    return push_dataset.read_table(folder).num_rows


def learn_online(node: ServiceNode, config: LearnerConfig, learner: OnlineLearner) -> None:
    """Follow the dataset until the node stops: a version when one is due, its progress on the bus. Each version
    trains in a process of its own at a lower priority (`online_learning.worker_init`): this process's threads
    keep answering predictions without waiting for the trainer's hold on the interpreter."""
    from services.learner.online_learning import worker_init

    progress = node.bus.publisher(topics.LEARNER_PROGRESS)
    spawn = multiprocessing.get_context("spawn")

    def trainer() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            1,
            mp_context=spawn,
            initializer=worker_init,
            initargs=(config.online.nice_increment, config.online.idle_priority),
        )

    pool = trainer()
    try:
        while not node.stop.wait(config.scan_period_s):
            try:
                pushes = dataset_size(learner.dataset)
                if not learner.due(pushes, time.monotonic()):
                    continue
                version = learner.train_version(time.monotonic(), pool)
            except (FeatureError, push_dataset.DatasetFormatError, ValueError, OSError, BrokenProcessPool) as exc:
                if isinstance(exc, BrokenProcessPool):  # the trainer died (killed, out of memory): a new one
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = trainer()
                learner.last_count, learner.last_s = dataset_size_or(learner), time.monotonic()
                node.event("warning", "online_training_failed", f"{learner.dataset}: {exc!r}"[:500])
                continue
            p = version.progress
            progress.put(p)
            node.event("info", "online_version", f"{p.model_id} on {p.pushes_seen} pushes: validation "
                       f"{p.validation_se2_m:.4f} m, test {p.test_se2_m:.4f} m; {p.reason}"[:500])  # fmt: skip
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def dataset_size_or(learner: OnlineLearner) -> int:
    """The dataset's size, or the last known one when it cannot be read (a retry waits for new pushes)."""
    try:
        return dataset_size(learner.dataset)
    except (push_dataset.DatasetFormatError, OSError, ValueError):
        return learner.last_count or 0


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, LearnerConfig)
    shelf = ModelShelf(Path(config.models_dir))
    node.bus.serve(topics.PREDICT, lambda request: predict(shelf, request), workers=2)
    publisher = node.bus.publisher(topics.MODEL)
    if config.online.dataset_dir:
        from services.learner.online_learning import OnlineLearner  # torch: only a learner that trains loads it

        learner = OnlineLearner(config, Path(config.online.dataset_dir), Path(config.models_dir))
        threading.Thread(target=learn_online, args=(node, config, learner), name="online", daemon=True).start()
    node.ready(f"watching {config.models_dir}" + (f"; learning online from {config.online.dataset_dir}"
                                                   if config.online.dataset_dir else ""))  # fmt: skip
    reported: set[Path] = set()
    ledger = AnnouncementLedger(Path(config.models_dir))  # what a predecessor on this folder announced
    while not node.stop.is_set():
        for model in shelf.scan():
            said = ledger.unwritable
            if not ledger.first_time(model):  # served, not announced again: a planner would switch back to it
                log.debug("%s was announced before this learner started", model.manifest.model_id)
                continue
            if ledger.unwritable and not said:
                node.event("warning", "announcement_ledger_unwritable", ledger.unwritable[:500])
            publisher.put(announcement(model))
            node.event("info", "model_announced", f"{model.manifest.model_id} ({model.manifest.architecture})")
        for folder, why in shelf.unreadable.items():
            if folder not in reported:
                node.event("warning", "model_unreadable", f"{folder}: {why}"[:500])
                reported.add(folder)
        reported &= set(shelf.unreadable)
        node.set_health("ok", f"{len(shelf.models)} model(s) from {config.models_dir}")
        node.stop.wait(config.scan_period_s)
