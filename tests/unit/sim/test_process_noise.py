"""The process noise: a smooth friction field with the configured (or the table material's) spread, per-push
draws that switch off one by one without shifting the others, the same numbers for the same seed, friction wear."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from pydantic import ValidationError

from services.sim.config import ProcessNoiseConfig
from services.sim.process_noise import FrictionField, FrictionWear, ProcessNoise
from services.sim.table_materials import TABLE_MATERIALS


def test_the_friction_field_has_its_spread_and_correlation_length():
    field = FrictionField(0.1, 0.05, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.45, 0.45, (4000, 2))
    f = field.factor(points)
    assert f.mean() == pytest.approx(1.0, abs=0.03)
    assert f.std() == pytest.approx(0.1, rel=0.3)
    near = field.factor(points + 0.005)  # 5 mm away: nearly the same friction
    far = field.factor(points + 0.2)  # 4 correlation lengths away: unrelated
    assert np.corrcoef(f, near)[0, 1] > 0.9
    assert abs(np.corrcoef(f, far)[0, 1]) < 0.2


def test_same_seed_same_draws():
    a, b = ProcessNoise(ProcessNoiseConfig(seed=5), 4), ProcessNoise(ProcessNoiseConfig(seed=5), 4)
    pts = np.array([[0.1, 0.2], [-0.3, 0.0]])
    assert np.array_equal(a.field.factor(pts), b.field.factor(pts))
    for _ in range(3):
        da, db = a.next_push(), b.next_push()
        assert da.table_friction_factor == db.table_friction_factor and da.tip_offset_m == db.tip_offset_m
        assert np.array_equal(da.load_noise, db.load_noise)


def test_switching_one_part_off_leaves_the_others_draws_unchanged():
    full = ProcessNoise(ProcessNoiseConfig(seed=9), 4)
    no_tip = ProcessNoise(ProcessNoiseConfig(seed=9, tip_jitter_enabled=False, support_pressure_enabled=False), 4)
    for _ in range(3):
        a, b = full.next_push(), no_tip.next_push()
        assert a.table_friction_factor == b.table_friction_factor
        assert b.tip_offset_m == (0.0, 0.0) and not b.load_noise.any()
    off = ProcessNoise(ProcessNoiseConfig(friction_field_enabled=False, push_friction_enabled=False), 4)
    assert np.all(off.field.factor(np.zeros((3, 2))) == 1.0)
    assert off.next_push().table_friction_factor == 1.0


def test_the_pusher_friction_switches_off_without_the_tables():
    full = ProcessNoise(ProcessNoiseConfig(seed=9), 4)
    no_pusher = ProcessNoise(ProcessNoiseConfig(seed=9, pusher_friction_enabled=False), 4)
    for _ in range(3):
        a, b = full.next_push(), no_pusher.next_push()
        assert a.table_friction_factor == b.table_friction_factor and a.pusher_friction_factor != 1.0
        assert b.pusher_friction_factor == 1.0


def test_the_friction_field_takes_the_materials_spread_unless_one_is_given():
    for name, material in TABLE_MATERIALS.items():
        assert ProcessNoiseConfig(table_material=name).surface_std_ratio() == material.surface_std_ratio
    assert ProcessNoiseConfig().surface_std_ratio() == pytest.approx(0.017 / 0.15)  # abs, Yu 2016 V-1
    assert ProcessNoiseConfig(friction_field_std_ratio=0.02).surface_std_ratio() == 0.02
    field = ProcessNoise(ProcessNoiseConfig(table_material="pu"), 4).field
    assert field.std_ratio == pytest.approx(0.064 / 0.29)


def test_an_unknown_table_material_is_refused_naming_the_known_ones():
    with pytest.raises(ValidationError, match="table_material") as err:
        ProcessNoiseConfig.model_validate({"table_material": "steel"})
    assert "'abs'" in str(err.value) and "'pu'" in str(err.value)


def test_friction_wears_with_the_sliding_distance_towards_the_materials_figure():
    wear = FrictionWear(TABLE_MATERIALS["abs"].wear_ratio, 110.0)
    assert wear.factor() == 1.0
    factors = []
    for _ in range(40):
        wear.slide(25.0)
        factors.append(wear.factor())
    assert all(b < a for a, b in itertools.pairwise(factors))  # it only wears
    assert factors[-1] == pytest.approx(0.13 / 0.15, rel=1e-3)  # Yu 2016 V-2: abs 0.15 -> 0.13
    assert 1.0 - factors[3] > 0.5 * (1.0 - factors[-1])  # most of the wear early (Fig. 4)
    for bad in (math.nan, math.inf, -0.1):
        with pytest.raises(ValueError, match="sliding distance"):
            wear.slide(bad)
