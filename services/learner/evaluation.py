"""Test-set errors of a model (thesis 5.2): translation (cm), rotation (rad) and the SE(2) distance, and the same
for a predictor that always says 'no motion' (what a model must beat). Pure."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocols.push_predictor import PushPredictor
from protocols.se2 import se2_distance_arrays, wrap_angle
from services.learner.features import PushData


@dataclass(frozen=True)
class Errors:
    translation_cm: float
    rotation_rad: float
    se2_m: float

    def as_dict(self) -> dict[str, float]:
        return {"translation_cm": self.translation_cm, "rotation_rad": self.rotation_rad, "se2_m": self.se2_m}


def errors_between(pred: np.ndarray, truth: np.ndarray, rotation_weight: float) -> Errors:
    """Mean errors of (n, 3) predicted transforms against (n, 3) true ones (or one, broadcast)."""
    d = pred - truth
    return Errors(
        translation_cm=float(np.hypot(d[..., 0], d[..., 1]).mean() * 100),
        rotation_rad=float(np.abs(wrap_angle(d[..., 2])).mean()),
        se2_m=float(se2_distance_arrays(pred, truth, rotation_weight).mean()),
    )


def errors_of(pred: np.ndarray, data: PushData, rotation_weight: float) -> Errors:
    return errors_between(pred, data.y, rotation_weight)


def evaluate(predictor: PushPredictor, data: PushData, rotation_weight: float) -> Errors:
    return errors_of(predictor.predict(data.x), data, rotation_weight)


def no_motion_errors(data: PushData, rotation_weight: float) -> Errors:
    return errors_of(np.zeros_like(data.y), data, rotation_weight)
