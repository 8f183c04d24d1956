"""How sure a push model is: the uncertainty part of a model artifact (format version 3; 4 adds `tail_dof`) and
its evaluation with numpy. Every kind gives, per push, a law over the transform (x_T, y_T, gamma_T): a mean and a
3 x 3 covariance in physical units (m, m, rad); Gaussian, or a Student-t with `tail_dof` degrees of freedom (and
that covariance) where a recalibration found the outcomes heavier-tailed.

- "constant": a point model plus one covariance for every push, the covariance of its residuals on the
  validation set (the baseline a heteroscedastic model must beat);
- "ensemble": a deep ensemble (Lakshminarayanan et al. 2017) of the thesis network: the mean of its members,
  the covariance of their predictions (what they disagree on) plus a constant noise covariance fitted on the
  validation set (what none of them can know: the table's friction field, the camera);
- "heteroscedastic": a network with a mean head and a covariance head (its log-Cholesky factor in normalised
  output units), trained by the Gaussian negative log-likelihood;
- "sparse_gp": one sparse Gaussian process per output (Titsias 2009 inducing points, RBF kernel with a
  lengthscale per input; Bauza & Rodriguez 2017's model family), outputs independent given the inputs.

Pure: specs in, arrays out. The arrays live in the artifact's weights.npz under the names the specs give.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

Vec = NDArray[np.float64]
UncertaintyKind = Literal["constant", "ensemble", "heteroscedastic", "sparse_gp"]
#: the covariance head's six outputs: log of the Cholesky factor's diagonal, then its lower off-diagonal
CHOLESKY_OUTPUTS = ("log_l_x", "log_l_y", "log_l_yaw", "l_y_x", "l_yaw_x", "l_yaw_y")
#: bounds on the log-diagonal (normalised units): a standard deviation between 6e-6 and 150 spans
LOG_DIAGONAL_BOUNDS = (-12.0, 5.0)


class UncertaintyError(ValueError):
    """An uncertainty spec or array that gives no valid covariance (NaN, non-positive variance, not positive
    definite), or a model asked for a covariance it does not have."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class GpOutput(_Spec):
    """One output's Gaussian process, in normalised units: y = mean_constant + f(x) + noise."""

    output: str
    inducing: str = Field(description="(m, inputs) array: the inducing points in normalised inputs")
    mean_constant: float
    outputscale: float = Field(description="the RBF kernel's signal variance")
    noise_variance: float = Field(description="the likelihood's noise variance")
    lengthscales: tuple[float, ...] = Field(min_length=1, description="one per input (ARD)")
    alpha: str = Field(description="(m,) array: the predictive mean's weights on the inducing points")
    inverse_gap: str = Field(description="(m, m) array: Kmm^-1 - Sigma, the variance's quadratic form")

    @field_validator("outputscale", "noise_variance")
    @classmethod
    def _positive(cls, v: float) -> float:
        if not v > 0:
            raise ValueError(f"a variance must be positive, got {v}")
        return v

    @field_validator("lengthscales")
    @classmethod
    def _positive_lengths(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not all(x > 0 for x in v):
            raise ValueError(f"lengthscales must be positive, got {v}")
        return v


class GpSpec(_Spec):
    outputs: tuple[GpOutput, ...] = Field(min_length=1)


class UncertaintySpec(_Spec):
    kind: UncertaintyKind
    noise_covariance: tuple[tuple[float, ...], ...] | None = Field(
        default=None, description="3 x 3, physical units, added to every push's covariance (constant, ensemble)"
    )
    members_count: int = Field(default=0, ge=0, le=100, description="ensemble: how many member head sets")
    covariance_head: str = Field(default="", description="heteroscedastic: the head whose outputs are CHOLESKY_OUTPUTS")
    gp: GpSpec | None = None
    output_correlation: tuple[tuple[float, ...], ...] | None = Field(
        default=None,
        description="sparse_gp: 3 x 3 correlation of the outputs' residuals (validation), the GPs' "
        "variances on its diagonal; None: independent outputs",
    )
    covariance_scale: float = Field(
        default=1.0, gt=0, le=1e6, description="every covariance is multiplied by it: a recalibration on validation"
    )
    output_scales: tuple[float, float, float] = Field(
        default=(1.0, 1.0, 1.0),
        description="per output (x, y, yaw): its variance times s_i, covariances times sqrt(s_i s_j) (the "
        "correlations kept); a recalibration on validation, after covariance_scale",
    )
    tail_dof: float | None = Field(
        default=None,
        description="degrees of freedom of a multivariate Student-t law around the mean, with the covariance above "
        "(its scale matrix cov (nu - 2) / nu); None: Gaussian. Fitted on validation with the scales (version 4)",
    )
    calibration: dict[str, float] = Field(default_factory=dict, description="validation-set figures of the fit")

    @field_validator("tail_dof")
    @classmethod
    def _tail_dof(cls, v: float | None) -> float | None:
        if v is not None and not (math.isfinite(v) and 2.0 < v <= 1e6):
            raise UncertaintyError(f"tail_dof must be finite and in (2, 1e6] (a Student-t with a covariance), got {v}")
        return v

    @field_validator("output_scales")
    @classmethod
    def _positive_scales(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(x) and 0 < x <= 1e6 for x in v):
            raise UncertaintyError(f"output_scales must be finite and in (0, 1e6], got {v}")
        return v

    @field_validator("noise_covariance", "output_correlation")
    @classmethod
    def _positive_definite(cls, v: tuple[tuple[float, ...], ...] | None) -> tuple[tuple[float, ...], ...] | None:
        if v is not None:
            check_covariance(np.array(v, dtype=float), "a covariance or correlation")
        return v


def check_covariance(cov: Vec, what: str) -> None:
    """UncertaintyError unless `cov` is a finite, symmetric, positive definite 3 x 3 matrix (or a stack of them)."""
    c = np.asarray(cov, dtype=float)
    if c.shape[-2:] != (3, 3):
        raise UncertaintyError(f"{what}: a covariance is 3 x 3, got shape {c.shape}")
    if not np.isfinite(c).all():
        raise UncertaintyError(f"{what}: the covariance holds NaN or infinite values")
    if not np.allclose(c, np.swapaxes(c, -1, -2), rtol=1e-6, atol=1e-15):
        raise UncertaintyError(f"{what}: the covariance is not symmetric")
    diag = np.diagonal(c, axis1=-2, axis2=-1)
    if (diag <= 0).any():
        raise UncertaintyError(f"{what}: a variance is not positive (diagonal {np.min(diag):.3g})")
    try:
        np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        raise UncertaintyError(f"{what}: the covariance is not positive definite") from None


def se2_spreads(cov: Vec, rotation_weight_m_per_rad: float) -> Vec:
    """Each push's predicted SE(2) spread (1 sigma, m) from (n, 3, 3) covariances of (x, y, yaw): the
    translation's sqrt(var x + var y) plus w times yaw's sigma, the SE(2) distance's weighting (thesis 3.3.2)."""
    cov = np.asarray(cov, dtype=float)
    if cov.ndim != 3 or cov.shape[1:] != (3, 3):
        raise ValueError(f"covariances must be (n, 3, 3), got {cov.shape}")
    var = np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None)
    return np.sqrt(var[:, 0] + var[:, 1]) + rotation_weight_m_per_rad * np.sqrt(var[:, 2])


def cholesky_covariance(raw: Vec, span: Vec) -> Vec:
    """(n, 6) covariance-head outputs -> (n, 3, 3) covariances in physical units: L L^T in normalised units,
    scaled by the outputs' spans."""
    lo, hi = LOG_DIAGONAL_BOUNDS
    n = raw.shape[0]
    chol = np.zeros((n, 3, 3))
    diag = np.exp(np.clip(raw[:, :3], lo, hi))
    chol[:, 0, 0], chol[:, 1, 1], chol[:, 2, 2] = diag[:, 0], diag[:, 1], diag[:, 2]
    chol[:, 1, 0], chol[:, 2, 0], chol[:, 2, 1] = raw[:, 3], raw[:, 4], raw[:, 5]
    cov = chol @ np.swapaxes(chol, 1, 2)
    return cov * span[None, :, None] * span[None, None, :]


def ensemble_covariance(member_means: Vec) -> Vec:
    """(members, n, 3) member predictions -> (n, 3, 3) covariance of the members around their mean."""
    d = member_means - member_means.mean(axis=0, keepdims=True)
    return np.einsum("kni,knj->nij", d, d) / max(len(member_means) - 1, 1)


def rbf(x: Vec, z: Vec, lengthscales: Vec, outputscale: float) -> Vec:
    a, b = x / lengthscales, z / lengthscales
    sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return outputscale * np.exp(-0.5 * np.maximum(sq, 0.0))


def gp_predict(spec: GpSpec, weights: dict[str, Vec], x_norm: Vec, outputs: tuple[str, ...]) -> tuple[Vec, Vec]:
    """Normalised inputs -> (n, outputs) means and variances (noise included), normalised units."""
    mean = np.empty((len(x_norm), len(outputs)))
    var = np.empty_like(mean)
    for g in spec.outputs:
        j = outputs.index(g.output)
        k = rbf(x_norm, weights[g.inducing], np.array(g.lengthscales), g.outputscale)
        mean[:, j] = g.mean_constant + k @ weights[g.alpha]
        latent = g.outputscale - np.einsum("nm,mk,nk->n", k, weights[g.inverse_gap], k)
        var[:, j] = np.maximum(latent, 0.0) + g.noise_variance
    return mean, var


def check_arrays(spec: UncertaintySpec, weights: dict[str, Vec], n_inputs: int, where: object) -> None:
    """The arrays a spec names exist, have the shapes it needs and hold finite numbers."""
    if spec.gp is None:
        return
    for g in spec.gp.outputs:
        z = weights.get(g.inducing)
        if z is None or z.ndim != 2 or z.shape[1] != n_inputs:
            raise UncertaintyError(
                f"{where}: GP {g.output}: inducing points {g.inducing!r} missing or not (m, {n_inputs})"
            )
        m = z.shape[0]
        if len(g.lengthscales) != n_inputs:
            raise UncertaintyError(f"{where}: GP {g.output}: {len(g.lengthscales)} lengthscales for {n_inputs} inputs")
        for name, shape in ((g.inducing, (m, n_inputs)), (g.alpha, (m,)), (g.inverse_gap, (m, m))):
            a = weights.get(name)
            if a is None or a.shape != shape:
                raise UncertaintyError(f"{where}: GP {g.output}: array {name!r} missing or not {shape}")
            if not np.isfinite(a).all():
                raise UncertaintyError(f"{where}: GP {g.output}: array {name!r} holds NaN or infinite values")
