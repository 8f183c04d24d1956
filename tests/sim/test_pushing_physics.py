"""Pushing is physically faithful, not just stable: the simulated arm pushes the box in-process (no protocol),
set-up errors and process noise off, and the result is checked against the rigid quasi-static reference
(`services/sim/quasi_static_reference.py`, written independently of the sim): a centre push translates, mirrored
pushes mirror, the result does not depend on the box's world yaw, a weighted corner turns the box away from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab_config.cell import BoxConfig, CellConfig
from protocols.se2 import SE2Pose
from services.sim.box_pushes import PushOutcome, SidePush, run_side_push
from services.sim.cell_errors import no_errors
from services.sim.config import ContactConfig, SimConfig
from services.sim.fidelity_bench import NOISE_OFF, reference
from services.sim.physics import CellPhysics
from services.sim.quasi_static_reference import corner_supports, simulate_push
from services.sim.scripted_push import InProcessArm

BOX_AT_M = (0.0, -0.05)


class Cell:
    def __init__(self, tmp_path, variant: str = "A", support_model: str = "corners") -> None:
        self.cell = CellConfig(box=BoxConfig.model_validate({"variant": variant}))
        self.sim = SimConfig(contact=ContactConfig.model_validate({"support_model": support_model}), noise=NOISE_OFF)
        self.physics = CellPhysics(self.cell, self.sim, no_errors(), tmp_path)
        self.arm = InProcessArm.for_cell(self.physics)

    def push(self, push: SidePush, yaw_deg: float = 0.0) -> PushOutcome:
        self.physics.reset_box(SE2Pose.of(*BOX_AT_M, math.radians(yaw_deg)))
        out = run_side_push(self.arm, push)
        assert self.arm.contact_seen
        assert self.physics.warning_counts() == {}
        assert self.physics.contacts.arm_collisions() == []
        return out


@pytest.fixture(scope="module")
def corners(tmp_path_factory) -> Cell:
    return Cell(tmp_path_factory.mktemp("corners"))


def _within(value: float, ref: float, ratio: float, floor: float = 0.0) -> bool:
    return abs(value - ref) <= max(ratio * abs(ref), floor)


def test_centre_push_translates_straight(corners):
    out = corners.push(SidePush(0.0))
    assert 0.0295 < out.forward_m < 0.0305
    assert abs(out.sideways_m) < 0.0002
    assert abs(math.degrees(out.rotation_rad)) < 0.05


def test_mirrored_pushes_mirror_within_one_percent(corners):
    plus, minus = corners.push(SidePush(0.05)), corners.push(SidePush(-0.05))
    assert plus.rotation_rad > math.radians(3)
    assert abs(plus.rotation_rad + minus.rotation_rad) <= 0.01 * plus.rotation_rad
    assert abs(plus.sideways_m + minus.sideways_m) <= 0.01 * abs(plus.sideways_m)
    assert abs(plus.forward_m - minus.forward_m) <= 0.01 * plus.forward_m


@pytest.mark.parametrize("push", [SidePush(0.05), SidePush(0.0, 0.4)], ids=["+5 cm", "0.4 rad"])
def test_pushes_match_the_quasi_static_reference_for_four_corners(corners, push):
    out, ref = corners.push(push), reference(corners.cell, corners.sim, push, "corners")
    assert _within(out.rotation_rad, ref.rotation_rad, 0.10)
    ref_t = np.array([ref.forward_m, ref.sideways_m])
    assert np.linalg.norm(out.translation_m - ref_t) <= 0.10 * np.linalg.norm(ref_t)
    # the tip sticks where rigid Coulomb friction sticks: only the round tip rolls along the side
    assert ref.sticking_fraction == 1.0 and out.slip_m < ref.slip_m + 0.0005


def test_uniform_support_matches_the_uniform_reference(tmp_path):
    cell, push = Cell(tmp_path, support_model="uniform"), SidePush(0.05)
    out, ref = cell.push(push), reference(cell.cell, cell.sim, push, "uniform")
    assert _within(out.rotation_rad, ref.rotation_rad, 0.10)
    assert out.rotation_rad > 1.5 * reference(cell.cell, cell.sim, push, "corners").rotation_rad  # pressure matters


@pytest.mark.parametrize("push", [SidePush(0.05), SidePush(0.0, 0.4)], ids=["+5 cm", "0.4 rad"])
def test_results_do_not_depend_on_the_box_world_yaw(corners, push):
    """Yaws either side of where MuJoCo's contact tangent flips (60 deg) and across the half turn."""
    rotations = np.array([corners.push(push, yaw).rotation_rad for yaw in (0.0, 55.0, 61.0, 90.0, 150.0)])
    spread = np.max(np.abs(rotations - rotations.mean()))
    assert spread <= max(0.02 * abs(rotations.mean()), math.radians(0.1)), np.degrees(rotations)


def test_a_weighted_corner_turns_the_box_so_its_lighter_end_leads(tmp_path):
    """Object B: the block sits in the (+x, +y) corner. A push through the geometric centre along +y pivots near
    the heavy end, so the light (-x) end advances: the box turns clockwise, as the reference with B's centre of
    mass predicts."""
    cell = Cell(tmp_path, variant="B")
    out = cell.push(SidePush(0.0))
    assert math.degrees(out.rotation_rad) < -2.0
    b = cell.cell.box
    _, com = b.mass_and_com()
    ref = simulate_push(
        b.length_m,
        b.width_m,
        corner_supports(b.length_m, b.width_m, com),
        cell.cell.robot.pusher_radius_m,
        cell.sim.contact.pusher_friction_ratio,
        0.0,
    )
    assert _within(out.rotation_rad, ref.rotation_rad, 0.15)


def test_pusher_box_friction_is_isotropic(corners):
    """Both tangent directions carry the same friction, so MuJoCo's choice of contact frame cannot matter."""
    pair = corners.physics.model.pair("pusher_box")
    assert (
        pair.friction[0] == pytest.approx(pair.friction[1]) == pytest.approx(corners.sim.contact.pusher_friction_ratio)
    )
