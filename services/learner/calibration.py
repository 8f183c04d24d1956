"""Is a model as sure as it should be? For predictions of a mean and a 3 x 3 covariance per push against the
outcomes: the negative log-likelihood, and the fraction of outcomes inside the predicted central regions, per
output (an interval of the marginal) and joint (an ellipsoid). A calibrated model puts 68 % of outcomes inside
its 68 % regions.

The law around the mean is Gaussian (the joint region: the Mahalanobis distance's chi-square law with 3 degrees
of freedom) or, where the artifact names `tail_dof` = nu, a multivariate Student-t with that covariance (scale
matrix cov (nu - 2) / nu; marginals t with nu degrees of freedom, the joint region: Mahalanobis / 3 ~ F(3, nu)).
Pushing's outcomes are heavier-tailed than a Gaussian (Yu et al. 2016 Table IV: "at least three modes"): with one
covariance, a Gaussian's 68 % region then holds too many and its 95 % region too few."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import special

from protocols.model_artifact import THESIS_OUTPUTS
from protocols.se2 import se2_distance_arrays, wrap_angle

Vec = NDArray[np.float64]
LEVELS = (0.68, 0.95)
#: nominal levels of the reliability figure
RELIABILITY_LEVELS = tuple(round(0.05 * k, 2) for k in range(1, 20))


def chi2_3_cdf(q: Vec) -> Vec:
    """The chi-square distribution function with 3 degrees of freedom (closed form)."""
    q = np.maximum(np.asarray(q, dtype=float), 0.0)
    return special.erf(np.sqrt(q / 2.0)) - np.sqrt(2.0 * q / math.pi) * np.exp(-q / 2.0)


def _checked_dof(tail_dof: float | None) -> float | None:
    """A Student-t with a covariance needs nu > 2 (finite); anything else is refused, naming it."""
    if tail_dof is not None and not (math.isfinite(tail_dof) and tail_dof > 2.0):
        raise ValueError(f"tail_dof must be finite and > 2 (a Student-t with a covariance), got {tail_dof}")
    return tail_dof


def marginal_reach(z_abs: Vec, tail_dof: float | None = None) -> Vec:
    """The mass of the central interval of one output's marginal that just reaches |residual| / std = `z_abs`."""
    z = np.abs(np.asarray(z_abs, dtype=float))
    nu = _checked_dof(tail_dof)
    if nu is None:
        return np.asarray(special.erf(z / math.sqrt(2.0)), dtype=float)
    t = z * math.sqrt(nu / (nu - 2.0))  # std -> the t's scale
    return np.asarray(2.0 * special.stdtr(nu, t) - 1.0, dtype=float)


def joint_reach(maha2: Vec, tail_dof: float | None = None) -> Vec:
    """The mass of the central ellipsoid that just reaches Mahalanobis distance^2 `maha2` (against the covariance)."""
    q = np.maximum(np.asarray(maha2, dtype=float), 0.0)
    nu = _checked_dof(tail_dof)
    if nu is None:
        return chi2_3_cdf(q)
    return np.asarray(special.fdtr(3.0, nu, q * nu / (nu - 2.0) / 3.0), dtype=float)


def marginal_bound(level: float, tail_dof: float | None = None) -> float:
    """The |residual| / std at which `marginal_reach` is `level`: inside the level's interval is at or below it."""
    nu = _checked_dof(tail_dof)
    if nu is None:
        return float(math.sqrt(2.0) * special.erfinv(level))
    return float(special.stdtrit(nu, (1.0 + level) / 2.0) / math.sqrt(nu / (nu - 2.0)))


def joint_bound(level: float, tail_dof: float | None = None) -> float:
    """The Mahalanobis distance^2 at which `joint_reach` is `level`: inside the level's ellipsoid is at or below."""
    nu = _checked_dof(tail_dof)
    if nu is None:
        return float(special.chdtri(3.0, 1.0 - level))
    return float(special.fdtri(3.0, nu, level) * 3.0 * (nu - 2.0) / nu)


def negative_log_likelihood(maha2: Vec, log_det: Vec, tail_dof: float | None = None) -> Vec:
    """Per push, nats: of the Gaussian or Student-t law with the covariance whose log-determinant is `log_det`."""
    nu = _checked_dof(tail_dof)
    if nu is None:
        return np.asarray(0.5 * (maha2 + log_det + 3.0 * math.log(2.0 * math.pi)), dtype=float)
    ratio = (nu - 2.0) / nu  # scale matrix = covariance x ratio
    const = math.lgamma(nu / 2.0) - math.lgamma((nu + 3.0) / 2.0) + 1.5 * math.log(nu * math.pi)
    log_det_scale = log_det + 3.0 * math.log(ratio)
    return np.asarray(const + 0.5 * log_det_scale + 0.5 * (nu + 3.0) * np.log1p(maha2 / ratio / nu), dtype=float)


def mahalanobis2_and_log_det(cov: Vec, r: Vec) -> tuple[Vec, Vec]:
    """Per push: the squared Mahalanobis distance of residual r against covariance cov, and log det cov."""
    chol = np.linalg.cholesky(cov)
    z = np.linalg.solve(chol, r[..., None])[..., 0]
    return (z**2).sum(1), 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(1)


@dataclass(frozen=True)
class Calibration:
    """Figures of one model's predictions on one set of pushes."""

    pushes_count: int
    nll: float  # mean per push, nats, physical units (m, m, rad)
    se2_m: float  # the mean's SE(2) error
    coverage: dict[str, dict[float, float]]  # output or "joint" -> level -> fraction of outcomes inside
    predicted_std: dict[str, float]  # mean predicted standard deviation per output
    reliability: dict[str, list[float]] = field(default_factory=dict)  # output or "joint" -> observed per level

    def worst_gap_points(self) -> float:
        """The largest |observed - nominal| over the levels of LEVELS, outputs and joint, in percentage points."""
        return max(abs(v - level) * 100 for per in self.coverage.values() for level, v in per.items())

    def as_dict(self) -> dict[str, object]:
        return {
            "pushes_count": self.pushes_count,
            "nll": self.nll,
            "se2_m": self.se2_m,
            "coverage": {k: {f"{lv:.2f}": v for lv, v in per.items()} for k, per in self.coverage.items()},
            "predicted_std": self.predicted_std,
            "reliability_levels": list(RELIABILITY_LEVELS),
            "reliability": self.reliability,
        }

    def summary(self) -> str:
        cover = ", ".join(
            f"{k} {' / '.join(f'{v * 100:.0f}' for v in per.values())}" for k, per in self.coverage.items()
        )
        return f"NLL {self.nll:.3f}, SE(2) {self.se2_m * 1000:.2f} mm, % inside 68/95: {cover}"


def calibration_of(
    mean: Vec, cov: Vec, truth: Vec, rotation_weight: float, tail_dof: float | None = None
) -> Calibration:
    """Calibration of (n, 3) means and (n, 3, 3) covariances against (n, 3) outcomes (yaw differences wrapped), of
    the Gaussian law (`tail_dof` None) or the Student-t with `tail_dof` degrees of freedom."""
    r = truth - mean
    r[:, 2] = wrap_angle(r[:, 2])
    maha2, log_det = mahalanobis2_and_log_det(cov, r)
    nll = negative_log_likelihood(maha2, log_det, tail_dof)
    std = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    # the probability mass of the central region that just reaches each outcome: inside a p-region iff <= p
    reach = {name: marginal_reach(r[:, j] / std[:, j], tail_dof) for j, name in enumerate(THESIS_OUTPUTS)}
    reach["joint"] = joint_reach(maha2, tail_dof)
    return Calibration(
        pushes_count=len(mean),
        nll=float(nll.mean()),
        se2_m=float(se2_distance_arrays(mean, truth, rotation_weight).mean()),
        coverage={k: {lv: float((u <= lv).mean()) for lv in LEVELS} for k, u in reach.items()},
        predicted_std={name: float(std[:, j].mean()) for j, name in enumerate(THESIS_OUTPUTS)},
        reliability={k: [float((u <= lv).mean()) for lv in RELIABILITY_LEVELS] for k, u in reach.items()},
    )
