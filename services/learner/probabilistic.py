"""Push models that say how sure they are (`protocols/model_uncertainty.py`): a constant covariance on a point
model, a deep ensemble of the thesis network, a heteroscedastic network trained by the Gaussian negative
log-likelihood, and a sparse Gaussian process (gpytorch). Each comes out as a model artifact in memory whose
`predict_distribution` gives a mean and a covariance per push. No I/O: arrays in, artifacts out.

Covariances fitted on the validation set (the constant model's, the ensemble's noise term) use validation
residuals only; the test set is never seen here."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from protocols import model_artifact as ma
from protocols.model_uncertainty import (
    CHOLESKY_OUTPUTS,
    LOG_DIAGONAL_BOUNDS,
    GpOutput,
    GpSpec,
    UncertaintySpec,
    ensemble_covariance,
    rbf,
)
from protocols.se2 import wrap_angle
from services.learner.calibration import (
    LEVELS,
    joint_bound,
    mahalanobis2_and_log_det,
    marginal_bound,
    negative_log_likelihood,
)
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.features import PushData, Split
from services.learner.networks import N1, LayerSpec, NetSpec, PushNet, linear_arrays, make_optimizer
from services.learner.training import (
    TrainedModel,
    _tensor_scaling,
    normalised_training_set,
    start_training,
    train_epoch,
    train_net,
)

#: members of the deep ensemble (Lakshminarayanan et al. 2017 used 5; the config's uncertainty block sets it)
ENSEMBLE_MEMBERS_COUNT = 5
#: the heteroscedastic network: two hidden layers of 128 relu units, mean (3) and log-Cholesky (6) outputs
HETERO = NetSpec("hetero", (LayerSpec(128, "relu"), LayerSpec(128, "relu")))
#: inducing points per output of the sparse GP (Titsias 2009); all training pushes when fewer
GP_INDUCING_COUNT = 256
GP_ITERATIONS_COUNT = 150
#: the smallest eigenvalue a fitted noise covariance keeps, relative to its largest (positive definite)
EIGEN_FLOOR_RATIO = 1e-6

Epoch = Callable[[int, float, float], None]


def residuals(pred: np.ndarray, data: PushData) -> np.ndarray:
    """Outcome minus prediction, yaw wrapped: (n, 3)."""
    r = data.y - pred
    r[:, 2] = wrap_angle(r[:, 2])
    return r


def positive_definite(cov: np.ndarray) -> np.ndarray:
    """The nearest symmetric matrix with eigenvalues >= EIGEN_FLOOR_RATIO x the largest."""
    sym = 0.5 * (cov + cov.T)
    values, vectors = np.linalg.eigh(sym)
    floor = max(float(values.max()), 1e-18) * EIGEN_FLOOR_RATIO
    return (vectors * np.maximum(values, floor)) @ vectors.T


def _as_tuple(cov: np.ndarray) -> tuple[tuple[float, ...], ...]:
    sym = 0.5 * (cov + cov.T)
    return tuple(tuple(float(v) for v in row) for row in sym)


def _outer(scales: np.ndarray) -> np.ndarray:
    """(1, 3, 3) factors that scale output i's variance by scales[i] and covariances by sqrt(scales[i] scales[j])."""
    d = np.sqrt(scales)
    return d[None, :, None] * d[None, None, :]


class _CoverageGaps:
    """|observed - nominal| at each level of LEVELS, per output (0, 1, 2) and joint, of covariances `cov` with
    output i's variance times scales[i] (covariances times sqrt(scales[i] scales[j])), of the Gaussian law or the
    Student-t with `tail_dof` degrees of freedom, for the many scales a recalibration tries. What does not change
    with the scales is computed once: the Mahalanobis form's terms r_i r_j (cov^-1)_ij, each output's standardised
    residual, and each law's region bounds (a region's reach grows with the distance, so an outcome inside the
    level-l region is one at or below the level's bound: no distribution function per try)."""

    def __init__(self, cov: np.ndarray, r: np.ndarray) -> None:
        self.terms = (r[:, :, None] * r[:, None, :] * np.linalg.inv(cov)).reshape(len(r), 9)
        self.z = np.abs(r) / np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
        self._bounds: dict[float | None, tuple[list[float], list[float]]] = {}

    def _bounds_of(self, tail_dof: float | None) -> tuple[list[float], list[float]]:
        if tail_dof not in self._bounds:
            self._bounds[tail_dof] = (
                [joint_bound(lv, tail_dof) for lv in LEVELS],
                [marginal_bound(lv, tail_dof) for lv in LEVELS],
            )
        return self._bounds[tail_dof]

    def __call__(self, scales: np.ndarray, tail_dof: float | None = None) -> dict[str, list[float]]:
        d = np.sqrt(scales)
        maha2 = self.terms @ (1.0 / np.outer(d, d)).reshape(9)
        z = self.z / d
        joint, marginal = self._bounds_of(tail_dof)
        gaps = {"joint": [abs(float((maha2 <= b).mean()) - lv) for lv, b in zip(LEVELS, joint, strict=True)]}
        for j in range(3):
            gaps[str(j)] = [abs(float((z[:, j] <= b).mean()) - lv) for lv, b in zip(LEVELS, marginal, strict=True)]
        return gaps


def _worst(gaps: dict[str, list[float]]) -> float:
    return max(max(g) for g in gaps.values())


#: the recalibration's grids: one scale for all outputs, then each output's own, then a common factor again
SCALE_GRID = np.exp(np.linspace(math.log(0.05), math.log(50.0), 93))
OUTPUT_SCALE_GRID = np.exp(np.linspace(math.log(0.25), math.log(4.0), 57))
BALANCE_GRID = np.exp(np.linspace(math.log(0.5), math.log(2.0), 31))
#: the Student-t laws a recalibration tries beside the Gaussian: degrees of freedom (3 has the heaviest tails a
#: covariance allows at a whole number; 30 is close to Gaussian)
TAIL_DOF_GRID = (3.0, 4.0, 5.0, 6.0, 8.0, 12.0, 20.0, 30.0)
#: a Student-t replaces the Gaussian only where its validation NLL is lower by more than this (nats per push)
TAIL_MIN_NLL_GAIN = 0.005


@dataclass(frozen=True)
class CovarianceScales:
    """A recalibration: every covariance times `single`, then output i's variance times outputs[i]; the law
    Gaussian (`tail_dof` None) or Student-t."""

    single: float
    outputs: tuple[float, float, float]
    worst_gap_before: float  # fractions, on the set it was fitted on
    worst_gap: float
    tail_dof: float | None = None
    nll: float = math.nan  # mean per push on the set it was fitted on, nats


def fit_scales(
    cov: np.ndarray, r: np.ndarray, tail_dof: float | None = None, table: _CoverageGaps | None = None
) -> CovarianceScales:
    """Scales that bring the 68 % and 95 % regions (each output and joint) of covariances `cov` (n, 3, 3) closest
    to nominal for residuals `r` (n, 3), for one law: first one scale for all; then, where it narrows the worst
    gap further, one per output (each output's variance to its own best, then a common factor for the joint)."""
    ones = np.ones(3)
    gaps = table if table is not None else _CoverageGaps(cov, r)

    def worst(scales: np.ndarray) -> float:
        return _worst(gaps(scales, tail_dof))

    single = float(min(SCALE_GRID, key=lambda v: worst(ones * v)))
    per = np.full(3, single)
    for j in range(3):
        key, pick = str(j), np.arange(3) == j
        per[j] = min(OUTPUT_SCALE_GRID * single,
                     key=lambda v: max(gaps(np.where(pick, v, per), tail_dof)[key]))  # fmt: skip
    balanced = per * min(BALANCE_GRID, key=lambda v: worst(per * v))
    single_gap, per_gap = worst(ones * single), worst(balanced)
    outputs = ones if per_gap >= single_gap else balanced / single
    maha2, log_det = mahalanobis2_and_log_det(cov * _outer(outputs * single), r)
    nll = float(negative_log_likelihood(maha2, log_det, tail_dof).mean())
    return CovarianceScales(single, (float(outputs[0]), float(outputs[1]), float(outputs[2])),
                            _worst(gaps(ones)), min(single_gap, per_gap), tail_dof, nll)  # fmt: skip


def fit_law(cov: np.ndarray, r: np.ndarray) -> CovarianceScales:
    """The law around the mean and its scales: for the Gaussian and each Student-t of TAIL_DOF_GRID the scales of
    `fit_scales` (coverage), then the law with the lowest NLL (a Student-t only where it beats the Gaussian by
    more than TAIL_MIN_NLL_GAIN). Outcomes heavier-tailed than a Gaussian put too many inside its 68 % region and
    too few inside its 95 % one, which no scale mends; the tails' weight is a question of likelihood, which a few
    hundred pushes answer more steadily than the coverage of two levels."""
    table = _CoverageGaps(cov, r)  # one for every law tried
    gaussian = fit_scales(cov, r, table=table)
    best = min((fit_scales(cov, r, dof, table) for dof in TAIL_DOF_GRID), key=lambda f: f.nll)
    return best if best.nll < gaussian.nll - TAIL_MIN_NLL_GAIN else gaussian


def recalibrated(trained: TrainedModel, validation: PushData) -> TrainedModel:
    """The model with its covariances rescaled on the validation set and its law chosen there (`fit_law`;
    Kuleshov et al. 2018 recalibrate on held-out data), correlations kept. The worst validation gap before and
    after goes into the calibration."""
    art = trained.artifact
    u = art.manifest.uncertainty
    assert u is not None
    mean, cov = art.predict_distribution(validation.x)
    fit = fit_law(cov, residuals(mean, validation))
    fitted = {**u.calibration, "validation_worst_gap_before": fit.worst_gap_before,
              "validation_worst_gap": fit.worst_gap}  # fmt: skip
    scales = tuple(v * w for v, w in zip(fit.outputs, u.output_scales, strict=True))
    new_u = u.model_copy(update={"covariance_scale": fit.single * u.covariance_scale, "output_scales": scales,
                                 "tail_dof": fit.tail_dof, "calibration": fitted})  # fmt: skip
    m = art.manifest.model_copy(update={"uncertainty": new_u})
    return TrainedModel(ma.ModelArtifact(m, art.weights), trained.train_losses, trained.validation_losses,
                        trained.seconds, trained.final_train_m)  # fmt: skip


def with_constant_covariance(trained: TrainedModel, validation: PushData) -> TrainedModel:
    """The point model plus the covariance of its residuals on the validation set, the same for every push."""
    art = trained.artifact
    r = residuals(art.predict(validation.x), validation)
    cov = positive_definite(r.T @ r / len(r))
    u = UncertaintySpec(kind="constant", noise_covariance=_as_tuple(cov))
    m = art.manifest.model_copy(
        update={
            "uncertainty": u,
            "model_id": art.manifest.model_id + "-const",
            "architecture": art.manifest.architecture + "+const",
        }
    )
    constant = TrainedModel(ma.ModelArtifact(m, art.weights), trained.train_losses, trained.validation_losses,
                            trained.seconds, trained.final_train_m)  # fmt: skip
    return recalibrated(constant, validation)


def ensemble_member(artifact: ma.ModelArtifact, k: int) -> ma.ModelArtifact:
    """Member `k` of an ensemble as a model of its own (its network, the ensemble's normalisation and inputs)."""
    heads = tuple(h.model_copy(update={"member": 0}) for h in artifact.manifest.heads if h.member == k)
    if not heads or artifact.manifest.uncertainty is None or artifact.manifest.uncertainty.kind != "ensemble":
        raise ValueError(f"model {artifact.manifest.model_id} has no ensemble member {k}")
    names = {n for h in heads for layer in h.layers for n in (layer.weight, layer.bias)}
    manifest = artifact.manifest.model_copy(update={"heads": heads, "uncertainty": None})
    return ma.ModelArtifact(manifest, {n: artifact.weights[n] for n in names})


def train_ensemble(
    split: Split, cfg: LearnerConfig, seed: int, data_ref: ma.DataRef, model_id: str,
    spec: NetSpec = N1, members: int = ENSEMBLE_MEMBERS_COUNT, on_epoch: Epoch = lambda e, t, v: None,
    init: ma.ModelArtifact | None = None, protocol: TrainingProtocol | None = None,
) -> TrainedModel:  # fmt: skip
    """`members` thesis networks from different seeds (initialisation and minibatches); the mean of their
    predictions, their spread, and a noise covariance: the validation residuals' covariance less the members'
    mean spread there (what the members cannot tell apart is noise to all of them). `init` (an ensemble of as many
    members of this spec): each member starts from its network there, in its normalisation (a warm start);
    `protocol`: other than the configured one (fewer epochs for a warm start). Raises ValueError if `init` is not
    such an ensemble."""
    t0 = time.perf_counter()
    epochs = (protocol or cfg.protocol).epochs_count
    starts: list[ma.ModelArtifact | None] = [None] * members
    if init is not None:
        if init.members_count != members:
            raise ValueError(f"model {init.manifest.model_id} is not an ensemble of {members} members: "
                             f"{init.members_count}")  # fmt: skip
        starts = [ensemble_member(init, k) for k in range(members)]
    heads: list[ma.Head] = []
    weights: dict[str, np.ndarray] = {}
    first: TrainedModel | None = None
    for k in range(members):

        def member_epoch(e: int, t: float, v: float, k: int = k) -> None:
            on_epoch(k * epochs + e, t, v)

        trained = train_net(spec, split, cfg, seed * 1000 + k, data_ref, f"{model_id}-m{k}", on_epoch=member_epoch,
                            protocol=protocol, init=starts[k])  # fmt: skip
        first = first or trained
        for head in trained.artifact.manifest.heads:
            layers = []
            for layer in head.layers:
                w, b = f"m{k}.{layer.weight}", f"m{k}.{layer.bias}"
                weights[w], weights[b] = trained.artifact.weights[layer.weight], trained.artifact.weights[layer.bias]
                layers.append(layer.model_copy(update={"weight": w, "bias": b}))
            heads.append(head.model_copy(update={"layers": tuple(layers), "member": k}))
    assert first is not None
    base = first.artifact.manifest
    placeholder = UncertaintySpec(kind="ensemble", noise_covariance=_as_tuple(np.eye(3)), members_count=members - 1)
    draft = ma.ModelArtifact(base.model_copy(update={"heads": tuple(heads), "uncertainty": placeholder}), weights)
    members_pred = np.array([draft._heads_predict(split.validation.x, k) for k in range(members)])
    r = residuals(members_pred.mean(axis=0), split.validation)
    spread = ensemble_covariance(members_pred).mean(axis=0)  # the members' mean disagreement on validation
    noise = positive_definite(r.T @ r / len(r) - spread)
    u = UncertaintySpec(kind="ensemble", noise_covariance=_as_tuple(noise), members_count=members - 1)
    seconds = time.perf_counter() - t0
    manifest = base.model_copy(update={
        "model_id": model_id, "architecture": f"ensemble{members}x{spec.name}", "heads": tuple(heads),
        "uncertainty": u, "created_ns": time.time_ns(),
        "training": {**base.training, "seed": seed, "members": members, "seconds": round(seconds, 3),
                     **({"warm_start_from": init.manifest.model_id} if init is not None else {})},
    })  # fmt: skip
    ensemble = TrainedModel(ma.ModelArtifact(manifest, weights), first.train_losses, first.validation_losses,
                            seconds, first.final_train_m)  # fmt: skip
    return recalibrated(ensemble, split.validation)


def gaussian_nll(out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean negative log-likelihood of normalised targets under N(mean, L L^T), `out` = (mean 3, log-diagonal 3,
    off-diagonal 3) in normalised output units (the constant log(2 pi) left out)."""
    lo, hi = LOG_DIAGONAL_BOUNDS
    log_diag = out[:, 3:6].clamp(lo, hi)
    n = out.shape[0]
    chol = torch.zeros(n, 3, 3, dtype=out.dtype, device=out.device)
    idx = torch.arange(3, device=out.device)
    chol[:, idx, idx] = torch.exp(log_diag)
    chol[:, 1, 0], chol[:, 2, 0], chol[:, 2, 1] = out[:, 6], out[:, 7], out[:, 8]
    diff = (target - out[:, :3]).unsqueeze(-1)
    z = torch.linalg.solve_triangular(chol, diff, upper=False).squeeze(-1)
    return (0.5 * (z**2).sum(1) + log_diag.sum(1)).mean()


def train_heteroscedastic(
    split: Split, cfg: LearnerConfig, seed: int, data_ref: ma.DataRef, model_id: str,
    spec: NetSpec = HETERO, on_epoch: Epoch = lambda e, t, v: None,
) -> TrainedModel:  # fmt: skip
    """A network with 9 outputs (mean, log-Cholesky factor) trained by the Gaussian NLL on the thesis protocol;
    the epoch with the lowest validation NLL is kept. Losses reported: NLL per push (normalised units)."""
    t0 = time.perf_counter()
    generator, device, norm = start_training(split, cfg, seed)
    out_offset, out_span = _tensor_scaling(norm, device)

    def tensors(d: PushData) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.tensor(norm.normalise_inputs(d.x), dtype=torch.float32, device=device)
        return x, (torch.tensor(d.y, dtype=torch.float32, device=device) - out_offset) / out_span

    (x_tr, y_tr), (x_va, y_va) = tensors(split.train), tensors(split.validation)
    net = PushNet(spec, n_in=split.train.x.shape[1], n_out=9).to(device)
    last = net.linears()[-1]
    with torch.no_grad():  # start from a spread of 5 % of each output's range, uncorrelated
        last.weight[3:].mul_(0.1)
        last.bias[3:6].fill_(float(np.log(0.05)))
        last.bias[6:].zero_()
    optimizer = make_optimizer(spec, net.parameters())
    p = cfg.protocol
    train_losses, validation_losses = [], []
    best: tuple[float, dict[str, torch.Tensor]] | None = None
    for epoch in range(p.epochs_count):
        train_losses.append(train_epoch(net, optimizer, gaussian_nll, x_tr, y_tr, p, generator, clip_norm=10.0))
        with torch.inference_mode():
            val = float(gaussian_nll(net(x_va), y_va))
        validation_losses.append(val)
        if best is None or val < best[0]:
            best = (val, {k: v.detach().clone() for k, v in net.state_dict().items()})
        on_epoch(epoch, train_losses[-1], val)
    assert best is not None
    net.load_state_dict(best[1])
    net = net.cpu()
    weights: dict[str, np.ndarray] = {}
    body: list[ma.Layer] = []
    linears = net.linears()
    for i, (lin, layer) in enumerate(zip(linears[:-1], spec.hidden, strict=True)):
        weights[f"l{i}.w"], weights[f"l{i}.b"] = linear_arrays(lin)
        body.append(ma.Layer(weight=f"l{i}.w", bias=f"l{i}.b", activation=layer.activation))
    w_last, b_last = linear_arrays(linears[-1])
    weights["mean.w"], weights["mean.b"] = w_last[:, :3].copy(), b_last[:3].copy()
    weights["cov.w"], weights["cov.b"] = w_last[:, 3:].copy(), b_last[3:].copy()
    heads = (
        ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(*body, ma.Layer(weight="mean.w", bias="mean.b"))),
        ma.Head(outputs=CHOLESKY_OUTPUTS, layers=(*body, ma.Layer(weight="cov.w", bias="cov.b")), role="covariance"),
    )
    seconds = time.perf_counter() - t0
    manifest = ma.Manifest(
        model_id=model_id, architecture=spec.name, created_ns=time.time_ns(), normalisation=norm, heads=heads,
        inputs=split.train.inputs, data=data_ref,
        uncertainty=UncertaintySpec(kind="heteroscedastic", covariance_head="covariance",
                                    calibration={"validation_nll": best[0]}),
        training={"spec": spec.as_dict(), "protocol": p.model_dump(), "seed": seed, "seconds": round(seconds, 3),
                  "loss": "gaussian_nll", "train_losses": train_losses, "validation_losses": validation_losses},
    )  # fmt: skip
    return recalibrated(TrainedModel(ma.ModelArtifact(manifest, weights), train_losses, validation_losses, seconds),
                        split.validation)  # fmt: skip


def fit_sparse_gp(
    split: Split, cfg: LearnerConfig, seed: int, data_ref: ma.DataRef, model_id: str,
    inducing_count: int = GP_INDUCING_COUNT, iterations: int = GP_ITERATIONS_COUNT,
    on_epoch: Epoch = lambda e, t, v: None,
) -> TrainedModel:  # fmt: skip
    """One sparse GP per output (gpytorch: an ExactGP on an InducingPointKernel, i.e. Titsias' collapsed bound,
    RBF with a lengthscale per input), hyper-parameters and inducing points by Adam on that bound; the predictive
    arrays (Titsias 2009 eq. 6) are then computed in float64 for the artifact. The outputs' residuals are
    correlated (a push that turns the box more moves it less sideways): their correlation on the validation set
    joins the GPs' variances into one covariance per push."""
    import gpytorch

    t0 = time.perf_counter()
    torch.manual_seed(seed)
    norm, x, y = normalised_training_set(split, cfg)
    rng = np.random.default_rng(seed)
    m = min(inducing_count, len(x))
    z0 = x[rng.choice(len(x), m, replace=False)]
    xt = torch.tensor(x, dtype=torch.float64)
    weights: dict[str, np.ndarray] = {}
    outputs: list[GpOutput] = []
    losses: list[float] = []

    class Sgpr(gpytorch.models.ExactGP):
        def __init__(self, targets: torch.Tensor, likelihood: gpytorch.likelihoods.GaussianLikelihood) -> None:
            super().__init__(xt, targets, likelihood)
            self.mean_module = gpytorch.means.ConstantMean()
            base = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=x.shape[1]))
            self.covar_module = gpytorch.kernels.InducingPointKernel(
                base, inducing_points=torch.tensor(z0, dtype=torch.float64), likelihood=likelihood
            )

        def forward(self, v: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
            return gpytorch.distributions.MultivariateNormal(self.mean_module(v), self.covar_module(v))

    for j, name in enumerate(ma.THESIS_OUTPUTS):
        mu, sd = float(y[:, j].mean()), float(max(y[:, j].std(), 1e-9))
        target = torch.tensor((y[:, j] - mu) / sd, dtype=torch.float64)
        likelihood = gpytorch.likelihoods.GaussianLikelihood().double()
        model = Sgpr(target, likelihood).double()
        model.train()
        likelihood.train()
        optimizer = torch.optim.Adam(model.parameters(), lr=0.05)
        mll = gpytorch.mlls.ExactMarginalLogLikelihood(likelihood, model)
        for it in range(iterations):
            optimizer.zero_grad()
            loss = -mll(model(xt), target)
            loss.backward()
            optimizer.step()
            if it == iterations - 1:
                losses.append(float(loss.detach()))
        on_epoch(j, losses[-1], 0.0)
        base = model.covar_module.base_kernel
        ls = base.base_kernel.lengthscale.detach().numpy().reshape(-1)
        outputscale = float(base.outputscale.detach()) * sd**2
        noise = float(likelihood.noise.detach()) * sd**2
        c = mu + sd * float(model.mean_module.constant.detach())
        z = model.covar_module.inducing_points.detach().numpy().copy()
        alpha, gap = titsias_arrays(x, y[:, j] - c, z, ls, outputscale, noise)
        weights[f"gp.{j}.z"], weights[f"gp.{j}.alpha"], weights[f"gp.{j}.gap"] = z, alpha, gap
        outputs.append(GpOutput(output=name, inducing=f"gp.{j}.z", mean_constant=c, outputscale=outputscale,
                                noise_variance=noise, lengthscales=tuple(float(v) for v in ls),
                                alpha=f"gp.{j}.alpha", inverse_gap=f"gp.{j}.gap"))  # fmt: skip
    seconds = time.perf_counter() - t0
    manifest = ma.Manifest(
        model_id=model_id, architecture="GP", kind="sparse_gp", created_ns=time.time_ns(), normalisation=norm,
        inputs=split.train.inputs, data=data_ref,
        uncertainty=UncertaintySpec(kind="sparse_gp", gp=GpSpec(outputs=tuple(outputs))),
        training={"inducing_count": m, "iterations": iterations, "seed": seed, "seconds": round(seconds, 3),
                  "kernel": "RBF, ARD", "bound": "Titsias 2009 (gpytorch InducingPointKernel)",
                  "final_negative_mll": losses},
    )  # fmt: skip
    independent = ma.ModelArtifact(manifest, weights)
    mean, cov = independent.predict_distribution(split.validation.x)
    z = residuals(mean, split.validation) / np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    corr = positive_definite(np.corrcoef(z.T))
    corr = corr / np.sqrt(np.outer(np.diag(corr), np.diag(corr)))
    assert manifest.uncertainty is not None
    u = manifest.uncertainty.model_copy(update={"output_correlation": _as_tuple(corr)})
    correlated = ma.ModelArtifact(manifest.model_copy(update={"uncertainty": u}), weights)
    return recalibrated(TrainedModel(correlated, losses, [], seconds), split.validation)


def titsias_arrays(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, lengthscales: np.ndarray, outputscale: float, noise: float
) -> tuple[np.ndarray, np.ndarray]:
    """The sparse GP's predictive arrays (Titsias 2009): Sigma = (Kmm + Kmn Knm / s2)^-1, alpha = Sigma Kmn y / s2
    (mean = K*m alpha) and Kmm^-1 - Sigma (variance = k** - K*m (Kmm^-1 - Sigma) Km* + s2)."""
    m = len(z)
    kmm = rbf(z, z, lengthscales, outputscale) + 1e-8 * outputscale * np.eye(m)
    kmn = rbf(z, x, lengthscales, outputscale)
    a = kmm + kmn @ kmn.T / noise
    la = np.linalg.cholesky(0.5 * (a + a.T))
    sigma = np.linalg.solve(la.T, np.linalg.solve(la, np.eye(m)))
    lm = np.linalg.cholesky(kmm)
    kmm_inv = np.linalg.solve(lm.T, np.linalg.solve(lm, np.eye(m)))
    alpha = sigma @ (kmn @ y) / noise
    gap = kmm_inv - sigma
    return alpha, 0.5 * (gap + gap.T)
