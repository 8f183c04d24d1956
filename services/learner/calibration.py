"""Is a model as sure as it should be? For Gaussian predictions (a mean and a 3 x 3 covariance per push) against
the outcomes: the negative log-likelihood, and the fraction of outcomes inside the predicted central regions,
per output (an interval of the marginal) and joint (an ellipsoid: the Mahalanobis distance's chi-square law with
3 degrees of freedom). A calibrated model puts 68 % of outcomes inside its 68 % regions. Pure numpy."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from protocols.model_artifact import THESIS_OUTPUTS
from protocols.se2 import se2_distance_arrays, wrap_angle

Vec = NDArray[np.float64]
LEVELS = (0.68, 0.95)
#: nominal levels of the reliability figure
RELIABILITY_LEVELS = tuple(round(0.05 * k, 2) for k in range(1, 20))

_erf = np.vectorize(math.erf, otypes=[float])


def chi2_3_cdf(q: Vec) -> Vec:
    """The chi-square distribution function with 3 degrees of freedom (closed form)."""
    q = np.maximum(np.asarray(q, dtype=float), 0.0)
    return _erf(np.sqrt(q / 2.0)) - np.sqrt(2.0 * q / math.pi) * np.exp(-q / 2.0)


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


def calibration_of(mean: Vec, cov: Vec, truth: Vec, rotation_weight: float) -> Calibration:
    """Calibration of (n, 3) means and (n, 3, 3) covariances against (n, 3) outcomes (yaw differences wrapped)."""
    r = truth - mean
    r[:, 2] = wrap_angle(r[:, 2])
    chol = np.linalg.cholesky(cov)
    z = np.linalg.solve(chol, r[..., None])[..., 0]
    maha2 = (z**2).sum(1)
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(1)
    nll = 0.5 * (maha2 + log_det + 3.0 * math.log(2.0 * math.pi))
    std = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    # the probability mass of the central region that just reaches each outcome: inside a p-region iff <= p
    reach = {name: _erf(np.abs(r[:, j]) / std[:, j] / math.sqrt(2.0)) for j, name in enumerate(THESIS_OUTPUTS)}
    reach["joint"] = chi2_3_cdf(maha2)
    return Calibration(
        pushes_count=len(mean),
        nll=float(nll.mean()),
        se2_m=float(se2_distance_arrays(mean, truth, rotation_weight).mean()),
        coverage={k: {lv: float((u <= lv).mean()) for lv in LEVELS} for k, u in reach.items()},
        predicted_std={name: float(std[:, j].mean()) for j, name in enumerate(THESIS_OUTPUTS)},
        reliability={k: [float((u <= lv).mean()) for lv in RELIABILITY_LEVELS] for k, u in reach.items()},
    )
