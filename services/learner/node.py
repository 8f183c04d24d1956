"""Learner bus wiring: announce each model artifact that appears under models_dir (written by `pushlab train` or
`pushlab search`, here or on shared storage), and answer prediction queries with any announced model."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from protocols import topics
from protocols.messages import ModelAnnouncement, PredictReply, PredictRequest
from protocols.messages.model import Covariance
from protocols.model_artifact import pose_inputs
from protocols.model_shelf import ModelShelf, ShelvedModel
from services.learner.config import LearnerConfig
from services.runtime.service_node import ServiceNode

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


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, LearnerConfig)
    shelf = ModelShelf(Path(config.models_dir))
    node.bus.serve(topics.PREDICT, lambda request: predict(shelf, request), workers=2)
    publisher = node.bus.publisher(topics.MODEL)
    node.ready(f"watching {config.models_dir}")
    reported: set[Path] = set()
    while not node.stop.is_set():
        for model in shelf.scan():
            publisher.put(announcement(model))
            node.event("info", "model_announced", f"{model.manifest.model_id} ({model.manifest.architecture})")
        for folder, why in shelf.unreadable.items():
            if folder not in reported:
                node.event("warning", "model_unreadable", f"{folder}: {why}"[:500])
                reported.add(folder)
        reported &= set(shelf.unreadable)
        node.set_health("ok", f"{len(shelf.models)} model(s) from {config.models_dir}")
        node.stop.wait(config.scan_period_s)
