"""The stochastic cell pushed in-process: repeats of one push spread, more at a corner than at the centre; the
same seed gives the same results bit for bit; with the noise off, repeats agree; the table wears as the box
slides."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose
from services.sim.box_pushes import SidePush, run_side_push
from services.sim.cell_errors import no_errors
from services.sim.config import ProcessNoiseConfig, SimConfig
from services.sim.fidelity_bench import NOISE_OFF
from services.sim.physics import CellPhysics
from services.sim.scripted_push import InProcessArm
from services.sim.table_materials import TABLE_MATERIALS

CENTRE, CORNER = SidePush(0.0), SidePush(0.10)


def _rotations(tmp_path, noise: ProcessNoiseConfig, pushes: list[SidePush]) -> list[float]:
    physics = CellPhysics(CellConfig(), SimConfig(noise=noise), no_errors(), tmp_path)
    arm = InProcessArm.for_cell(physics)
    out = []
    for push in pushes:
        physics.reset_box(SE2Pose.of(0.0, -0.05, 0.0))
        out.append(run_side_push(arm, push).rotation_rad)
        assert physics.warning_counts() == {}
    return out


def test_repeats_spread_more_at_a_corner_than_at_the_centre(tmp_path):
    rotations = _rotations(tmp_path, ProcessNoiseConfig(), [CENTRE] * 5 + [CORNER] * 5)
    centre, corner = np.std(rotations[:5]), np.std(rotations[5:])
    assert 0 < centre < corner, (math.degrees(centre), math.degrees(corner))


def test_same_seed_same_results_bit_for_bit(tmp_path):
    pushes = [CENTRE, CORNER, CENTRE]
    first = _rotations(tmp_path / "a", ProcessNoiseConfig(seed=21), pushes)
    second = _rotations(tmp_path / "b", ProcessNoiseConfig(seed=21), pushes)
    other = _rotations(tmp_path / "c", ProcessNoiseConfig(seed=22), pushes)
    assert first == second
    assert first != other


def test_with_the_noise_off_repeats_agree(tmp_path):
    rotations = _rotations(tmp_path, NOISE_OFF, [CORNER] * 3)
    assert np.ptp(rotations) < math.radians(1e-4)


def test_each_part_of_the_noise_changes_the_result_on_its_own(tmp_path):
    """The whole table's friction scaled alike (push_friction) hardly moves a quasi-static push (rigid Coulomb
    pushing does not depend on it): measured 0.0003 deg here; every other part turns it by more than 0.001 deg."""
    quiet = _rotations(tmp_path / "off", NOISE_OFF, [CORNER])[0]
    at_least = {"push_friction": math.radians(1e-5)}
    for i, part in enumerate(("friction_field", "push_friction", "pusher_friction", "support_pressure", "tip_jitter")):
        alone = NOISE_OFF.model_copy(update={f"{part}_enabled": True})
        noisy = _rotations(tmp_path / str(i), alone, [CORNER])[0]
        assert abs(noisy - quiet) > at_least.get(part, math.radians(0.001)), part


def test_the_table_wears_where_the_box_slides_not_where_it_is_put(tmp_path):
    noise = NOISE_OFF.model_copy(update={"friction_wear_enabled": True, "friction_wear_scale_m": 0.5})
    physics = CellPhysics(CellConfig(), SimConfig(noise=noise), no_errors(), tmp_path)
    arm = InProcessArm.for_cell(physics)
    feet = physics.supports.foot_geoms
    new = physics.model.geom_friction[feet, 0].copy()
    physics.reset_box(SE2Pose.of(0.1, 0.05, 0.3))  # put somewhere: nothing slid
    assert physics.supports.noise.wear.slid_m == 0.0
    physics.reset_box(SE2Pose.of(0.0, -0.05, 0.0))
    run_side_push(arm, SidePush(0.0, distance_m=0.03))
    slid = physics.supports.noise.wear.slid_m
    assert slid == pytest.approx(0.03, abs=0.003)  # the box's path, not the pusher's
    worn = physics.model.geom_friction[feet, 0]
    expected = 1.0 - TABLE_MATERIALS["abs"].wear_ratio * (1.0 - math.exp(-slid / 0.5))
    assert np.allclose(worn, new * expected)
    assert physics.warning_counts() == {}
