"""The control space of thesis 3.4.1: three values in [0, 1] mapped to a push. The first picks the approach
point A and its inward normal on the box border (as exploration does, thesis 3.2.2), the second the push angle
beta in [-0.5, 0.5] rad, the third the distance d in [1, 3] cm. Pure maths, vectorised for batched sampling."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from protocols.messages import PushSpec
from protocols.push_geometry import Footprint, push_spec

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class ControlMap:
    footprint: Footprint
    angle_limit_rad: float = 0.5
    distance_range_m: tuple[float, float] = (0.01, 0.03)

    def pushes(self, controls: Vec) -> Vec:
        """(n, 3) controls -> (n, 5) thesis inputs x_A, y_A, alpha, beta, d (thesis 3.3.1)."""
        c = np.atleast_2d(np.asarray(controls, dtype=float))
        if c.shape[1] != 3 or not np.isfinite(c).all():
            raise ValueError(f"controls must be finite (n, 3) rows, got shape {c.shape}")
        border = self.footprint.border_points(c[:, 0])
        lo, hi = self.distance_range_m
        angle = (2.0 * np.clip(c[:, 1], 0.0, 1.0) - 1.0) * self.angle_limit_rad
        distance = lo + np.clip(c[:, 2], 0.0, 1.0) * (hi - lo)
        return np.column_stack([border, angle, distance])

    def push_spec(self, control: tuple[float, float, float] | Vec) -> PushSpec:
        """The PushSpec message the robot executes for one control."""
        row = self.pushes(np.asarray(control, dtype=float))[0]
        return push_spec(self.footprint, float(control[0]) % 1.0, float(row[3]), float(row[4]))


def random_controls(rng: np.random.Generator, n: int) -> Vec:
    """n controls drawn uniformly: random pushes (thesis 3.4.2)."""
    return rng.uniform(size=(n, 3))


def chained_controls(rng: np.random.Generator, n: int, previous_border: float, spread: float) -> Vec:
    """n controls whose approach points lie near the previous push's on the border (algorithm 3.2, lines 6-8):
    the border parameter drawn from N(previous, spread), wrapped to [0, 1); angle and distance uniform."""
    c = rng.uniform(size=(n, 3))
    c[:, 0] = (previous_border + rng.normal(0.0, spread, size=n)) % 1.0
    return c
