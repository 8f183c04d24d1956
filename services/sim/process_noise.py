"""The push-to-push randomness of a real cell (pure numpy, no MuJoCo): a spatial friction field over the table,
per-push draws of friction, support pressure and pusher tip position, and the table's wear. Drawn from one seeded
generator, so the same seed and the same pushes give the same results, bit for bit.

Why: repeated pushes that the sensors cannot tell apart end differently on real hardware (Bauza & Rodriguez 2017),
largely from material non-homogeneity and anisotropic friction (Ma et al. 2018, on the Yu et al. 2016 data).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.sim.config import ProcessNoiseConfig
from services.sim.table_materials import TABLE_MATERIALS

Vec = NDArray[np.float64]
#: random Fourier features of the friction field: enough for a smooth, stationary field
FIELD_FEATURES = 64
#: friction never drops below this share of its nominal value, whatever the draws
MIN_FRICTION_SHARE = 0.2


class FrictionField:
    """Table friction as a smooth random field: nominal * (1 + std * g(x, y)), g a unit-variance Gaussian field
    with squared-exponential correlation of length `correlation_m` (random Fourier features)."""

    def __init__(self, std_ratio: float, correlation_m: float, rng: np.random.Generator) -> None:
        self.std_ratio = std_ratio
        self.freqs = rng.normal(0.0, 1.0 / correlation_m, (FIELD_FEATURES, 2))
        self.phases = rng.uniform(0.0, 2 * math.pi, FIELD_FEATURES)
        self.amplitude = math.sqrt(2.0 / FIELD_FEATURES)

    def factor(self, points_table_m: Vec) -> Vec:
        """The friction factor (around 1) at table-frame points (n, 2)."""
        if self.std_ratio <= 0:
            return np.ones(len(points_table_m))
        g = self.amplitude * np.cos(np.asarray(points_table_m) @ self.freqs.T + self.phases).sum(axis=1)
        return np.maximum(1.0 + self.std_ratio * g, MIN_FRICTION_SHARE)


class FrictionWear:
    """The table's friction lost as the box slides over it (Yu 2016 V-2): 1 - wear * (1 - exp(-slid / scale)),
    the whole surface alike; the sliding distance is the box's path over the table, summed."""

    def __init__(self, wear_ratio: float, scale_m: float) -> None:
        self.wear_ratio, self.scale_m = wear_ratio, scale_m
        self.slid_m = 0.0

    def slide(self, distance_m: float) -> None:
        if not math.isfinite(distance_m) or distance_m < 0:
            raise ValueError(f"sliding distance must be finite and >= 0, got {distance_m}")
        self.slid_m += distance_m

    def factor(self) -> float:
        return 1.0 - self.wear_ratio * (1.0 - math.exp(-self.slid_m / self.scale_m))


@dataclass(frozen=True)
class PushDraw:
    """What one push meets: friction factors, a support load change, a tip offset."""

    table_friction_factor: float
    pusher_friction_factor: float
    load_noise: Vec  # unit-variance normal draws, one per support point (shaped into admissible changes later)
    tip_offset_m: tuple[float, float]  # in the plane of the table, flange x/y


class ProcessNoise:
    """The cell's random state: one generator for the field and every per-push draw, in a fixed order."""

    def __init__(self, cfg: ProcessNoiseConfig, n_supports: int) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        field_std = cfg.surface_std_ratio() if cfg.friction_field_enabled else 0.0
        self.field = FrictionField(field_std, cfg.friction_field_correlation_m, self.rng)
        self.n_supports = n_supports
        self.pushes_drawn = 0
        self.wear = FrictionWear(TABLE_MATERIALS[cfg.table_material].wear_ratio, cfg.friction_wear_scale_m)

    def reseed(self, seed: int) -> None:
        """Per-push draws from a new generator from here on (a benchmark run's own seed); the table's friction
        field stays as it was drawn: it belongs to the table, not to a run."""
        self.rng = np.random.default_rng(seed)

    def next_push(self) -> PushDraw:
        """Draw the next push's state. Every part draws its numbers even when switched off, so switching one part
        off leaves the others' sequences unchanged."""
        c, rng = self.cfg, self.rng
        table, pusher = rng.normal(0.0, 1.0, 2)
        loads = rng.normal(0.0, 1.0, self.n_supports)
        tip = rng.normal(0.0, 1.0, 2)
        self.pushes_drawn += 1
        f_std = c.push_friction_std_ratio if c.push_friction_enabled else 0.0
        p_std = c.pusher_friction_std_ratio if c.pusher_friction_enabled else 0.0
        tip_std = c.tip_jitter_std_m if c.tip_jitter_enabled else 0.0
        return PushDraw(
            table_friction_factor=max(1.0 + f_std * float(table), MIN_FRICTION_SHARE),
            pusher_friction_factor=max(1.0 + p_std * float(pusher), MIN_FRICTION_SHARE),
            load_noise=loads if c.support_pressure_enabled else np.zeros(self.n_supports),
            tip_offset_m=(tip_std * float(tip[0]), tip_std * float(tip[1])),
        )
