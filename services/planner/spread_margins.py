"""Planning with what the model cannot predict (issue 26): a chance constraint on the clearance. A push's outcome
is a law around the predicted pose (the model's covariance of the transform, in the box's frame); the box stays
`clearance + margin` clear of an obstacle with probability `confidence` when the margin covers that quantile of
its position along the worst direction (the largest eigenvalue of the x-y covariance) plus the corners' swing by
the yaw's quantile at the box's half diagonal. Gaussian, or the model's Student-t (`tail_dof`, covariance
`cov`: scale `cov (nu - 2) / nu`). Pure: covariances in, metres out."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


def quantile_factor(confidence: float, tail_dof: float | None) -> float:
    """How many standard deviations a one-sided `confidence` quantile lies from the mean."""
    if not 0.5 <= confidence < 1.0:
        raise ValueError(f"confidence must be in [0.5, 1), got {confidence}")
    from scipy import stats

    if tail_dof is None:
        return float(stats.norm.ppf(confidence))
    return float(stats.t.ppf(confidence, tail_dof) * math.sqrt((tail_dof - 2.0) / tail_dof))


def one_sigma_reach_m(cov: Vec, half_diagonal_m: float) -> Vec:
    """(n, 3, 3) covariances of (x, y, yaw) -> (n,) how far a box's edge may move, 1 sigma: the x-y position's
    largest standard deviation plus the half diagonal times the yaw's. A covariance holding NaN or inf reaches
    infinitely far: no clearance is enough, the push is never valid."""
    c = np.asarray(cov, dtype=float)
    if c.ndim != 3 or c.shape[1:] != (3, 3):
        raise ValueError(f"covariances must be (n, 3, 3), got {c.shape}")
    finite = np.isfinite(c).all(axis=(1, 2))
    c = np.where(finite[:, None, None], c, 0.0)
    a, b, d = c[:, 0, 0], c[:, 0, 1], c[:, 1, 1]
    largest = (a + d) / 2 + np.sqrt(((a - d) / 2) ** 2 + b**2)  # the 2 x 2 block's larger eigenvalue
    reach = np.sqrt(np.clip(largest, 0.0, None)) + half_diagonal_m * np.sqrt(np.clip(c[:, 2, 2], 0.0, None))
    return np.where(finite, reach, np.inf)


def clearance_margins_m(cov: Vec, half_diagonal_m: float, factor: float) -> Vec:
    """(n,) extra clearance each push needs at the quantile `factor` (`quantile_factor`)."""
    return factor * one_sigma_reach_m(cov, half_diagonal_m)
