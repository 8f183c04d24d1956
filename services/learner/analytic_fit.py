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


def _grid_errors(data: PushData, footprint: Footprint, grid: list[tuple[float, float]], w: float) -> list[float]:
    """`_error` at each (c, mu) of `grid`, in one integration of the pushes repeated once per point."""
    n = len(data)
    c = np.repeat([g[0] for g in grid], n)
    mu = np.repeat([g[1] for g in grid], n)
    pred = predict_transforms(np.tile(data.x, (len(grid), 1)), footprint.length_m, footprint.width_m, c, mu, STEPS)
    errors = se2_distance_arrays(pred, np.tile(data.y, (len(grid), 1)), w).reshape(len(grid), n)
    return [float(e.mean()) for e in errors]


def fit_analytic(
    train: PushData, footprint: Footprint, rotation_weight: float, data_ref: ma.DataRef, seed: int = 0,
    model_id: str | None = None,
) -> TrainedModel:  # fmt: skip
    if train.takes_pose:
        raise ValueError("the analytic model is physics of the push alone: it takes no pose input (hybrid does)")
    t0 = time.perf_counter()
    if len(train) > FIT_ROWS_MAX:
        train = train.subset(np.random.default_rng(seed).choice(len(train), FIT_ROWS_MAX, replace=False))
    half_diag = math.hypot(footprint.length_m, footprint.width_m) / 2
    best = (math.inf, 0.5 * half_diag, 0.3)
    grid = [(float(ratio) * half_diag, float(mu)) for ratio in np.linspace(*C_RATIO_RANGE, 8)
            for mu in np.linspace(*MU_RANGE, 7)]  # fmt: skip
    for (c_grid, mu_grid), err in zip(grid, _grid_errors(train, footprint, grid, rotation_weight), strict=True):
        best = min(best, (err, c_grid, mu_grid))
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


#: ridge weights tried for the residual (times the training rows); CV picks one, or none (the analytic model alone)
RIDGE_RATIOS = (0.01, 0.1, 1.0, 10.0)
#: with a prior (another object's hybrid), weights towards it up to leaning on it alone
PRIOR_RIDGE_RATIOS = (0.01, 0.1, 1.0, 10.0, 100.0)
CV_FOLDS = 5


def _prior_arrays(prior: ma.ModelArtifact, n_in: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A hybrid's residual coefficients (n_in + 1, 3) and the input scaling they were fitted in."""
    m = prior.manifest
    if m.kind != "hybrid" or m.normalisation is None or len(m.inputs) != n_in:
        raise ValueError(f"a prior must be a hybrid model of the same {n_in} inputs; {m.model_id} is a {m.kind} of "
                         f"{len(m.inputs)}")  # fmt: skip
    lo = np.array(m.normalisation.inputs_a)
    span = np.array(m.normalisation.inputs_b) - lo
    return np.vstack([prior.weights["fix.w"], prior.weights["fix.b"][None, :]]), lo, span


def fit_hybrid(
    train: PushData, footprint: Footprint, rotation_weight: float, data_ref: ma.DataRef, seed: int = 0,
    model_id: str | None = None, prior: ma.ModelArtifact | None = None,
) -> TrainedModel:  # fmt: skip
    """The analytic model plus a ridge-regularised linear correction of its residual (what it gets wrong, as a
    function of the push), the ridge weight chosen by cross-validation on the training set alone (so a model of
    30 pushes has seen 30 pushes); when no weight beats the analytic model in cross-validation, the correction is
    zero. Physics where it is right, data where it is not (cf. Kloss et al. 2017, Ajay et al. 2018).

    With `prior` (a hybrid of another object, transfer): the analytic part is fitted on these pushes, the
    residual's coefficients are shrunk towards the prior's instead of towards zero (in the prior's input
    scaling; the bias is free), and cross-validation may also choose the prior's correction unchanged."""
    t0 = time.perf_counter()
    base = fit_analytic(train.thesis_only(), footprint, rotation_weight, data_ref, seed)
    spec = base.artifact.manifest.limit_surface
    assert spec is not None
    analytic = predict_transforms(
        train.thesis_only().x, spec.length_m, spec.width_m, spec.c_m, spec.pusher_friction, STEPS
    )
    residual = train.y - analytic
    n_in = train.x.shape[1]  # the residual sees the box's pose too where the data has it as input
    ratios: tuple[float, ...]
    if prior is None:
        lo, hi = train.x.min(0), train.x.max(0)
        span = np.where(hi - lo > 1e-12, hi - lo, 1.0)
        centre, ratios = np.zeros((n_in + 1, 3)), tuple(RIDGE_RATIOS)
    else:
        centre, lo, span = _prior_arrays(prior, n_in)
        ratios = tuple(PRIOR_RIDGE_RATIOS)
    design = np.column_stack([(train.x - lo) / span, np.ones(len(train))])
    folds = np.random.default_rng(seed).permutation(len(train)) % CV_FOLDS

    def ridge(rows: np.ndarray, ratio: float) -> np.ndarray:
        if math.isinf(ratio):
            return centre
        a = design[rows]
        reg = ratio * len(a) * np.eye(a.shape[1])
        reg[-1, -1] = 0.0  # the bias is not shrunk
        return np.linalg.solve(a.T @ a + reg, a.T @ residual[rows] + reg @ centre)

    def cv_error(ratio: float | None) -> float:
        errs = []
        for k in range(CV_FOLDS):
            held = folds == k
            if not held.any() or held.all():
                continue
            fix = 0.0 if ratio is None else design[held] @ ridge(~held, ratio)
            errs.append(se2_distance_arrays(analytic[held] + fix, train.y[held], rotation_weight).mean())
        return float(np.mean(errs)) if errs else math.inf

    candidates = (None, *ratios) + ((math.inf,) if prior is not None else ())
    scores = {ratio: cv_error(ratio) for ratio in candidates}
    chosen = min(scores, key=lambda r: scores[r])
    coef = np.zeros((n_in + 1, 3)) if chosen is None else ridge(np.ones(len(train), bool), chosen)
    weights = {"fix.w": coef[:n_in].copy(), "fix.b": coef[n_in].copy()}
    seconds = time.perf_counter() - t0
    manifest = ma.Manifest(
        model_id=model_id or f"hybrid-{seed}",
        architecture="hybrid",
        kind="hybrid",
        created_ns=time.time_ns(),
        limit_surface=spec,
        normalisation=ma.Normalisation(
            inputs_a=tuple(float(v) for v in lo), inputs_b=tuple(float(v) for v in lo + span),
            outputs_a=(0.0,) * 3, outputs_b=(1.0,) * 3,
        ),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(ma.Layer(weight="fix.w", bias="fix.b"),)),),
        inputs=train.inputs,
        data=data_ref,
        training={"analytic": base.artifact.manifest.training, "residual": "ridge-regularised linear",
                  "ridge_ratio": chosen, "cv_se2_m": {str(k): v for k, v in scores.items()},
                  "prior": prior.manifest.model_id if prior is not None else None, "seconds": round(seconds, 3)},
    )  # fmt: skip
    return TrainedModel(ma.ModelArtifact(manifest, weights), seconds=seconds)
