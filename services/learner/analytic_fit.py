"""The analytic baseline (protocols/limit_surface.py) fitted to a training set: the limit surface's c and the
pusher friction mu that minimise the mean SE(2) error, by a coarse grid and then a shrinking pattern search.
Pure: arrays in, an artifact out."""

from __future__ import annotations

import math
import time

import numpy as np

from protocols import model_artifact as ma
from protocols.limit_surface import predict_transforms
from protocols.push_geometry import Footprint
from protocols.se2 import se2_distance_arrays
from services.learner.features import PushData
from services.learner.training import TrainedModel

#: c as a share of the half-diagonal: from a point-like support (small) past the corners-only one (1.0)
C_RATIO_RANGE = (0.15, 1.2)
MU_RANGE = (0.0, 1.5)
#: rows the fit looks at (a random subset of a larger training set: the error surface is smooth)
FIT_ROWS_MAX = 1500
STEPS = 40


def _error(data: PushData, footprint: Footprint, c_m: float, mu: float, w: float) -> float:
    pred = predict_transforms(data.x, footprint.length_m, footprint.width_m, c_m, mu, STEPS)
    return float(se2_distance_arrays(pred, data.y, w).mean())


def fit_analytic(
    train: PushData, footprint: Footprint, rotation_weight: float, data_ref: ma.DataRef, seed: int = 0,
    model_id: str | None = None,
) -> TrainedModel:  # fmt: skip
    t0 = time.perf_counter()
    if len(train) > FIT_ROWS_MAX:
        train = train.subset(np.random.default_rng(seed).choice(len(train), FIT_ROWS_MAX, replace=False))
    half_diag = math.hypot(footprint.length_m, footprint.width_m) / 2
    best = (math.inf, 0.5 * half_diag, 0.3)
    for ratio in np.linspace(*C_RATIO_RANGE, 8):
        for mu in np.linspace(*MU_RANGE, 7):
            err = _error(train, footprint, float(ratio) * half_diag, float(mu), rotation_weight)
            best = min(best, (err, float(ratio) * half_diag, float(mu)))
    step_c, step_mu = 0.08 * half_diag, 0.12
    err, c_m, mu = best
    while step_c > 0.002 * half_diag:
        improved = False
        for dc, dmu in ((step_c, 0), (-step_c, 0), (0, step_mu), (0, -step_mu)):
            c_try = min(max(c_m + dc, C_RATIO_RANGE[0] * half_diag), C_RATIO_RANGE[1] * half_diag)
            mu_try = min(max(mu + dmu, MU_RANGE[0]), MU_RANGE[1])
            e = _error(train, footprint, c_try, mu_try, rotation_weight)
            if e < err - 1e-12:
                err, c_m, mu, improved = e, c_try, mu_try, True
        if not improved:
            step_c, step_mu = step_c / 2, step_mu / 2
    seconds = time.perf_counter() - t0
    manifest = ma.Manifest(
        model_id=model_id or f"analytic-{seed}",
        architecture="analytic",
        kind="limit_surface",
        created_ns=time.time_ns(),
        limit_surface=ma.LimitSurfaceSpec(
            length_m=footprint.length_m, width_m=footprint.width_m, c_m=c_m, pusher_friction=mu, steps_count=STEPS
        ),
        data=data_ref,
        training={"fitted on rows": len(train), "train_se2_m": err, "seconds": round(seconds, 3),
                  "model": "quasi-static, ellipsoidal limit surface (Lynch, Maekawa & Tanie 1992)"},
    )  # fmt: skip
    return TrainedModel(ma.ModelArtifact(manifest, {}), seconds=seconds)
