"""Every object variant steps a 1 s random-control rollout with no MuJoCo warning."""

from __future__ import annotations

import numpy as np
import pytest

from lab_config.cell import BoxConfig, CellConfig, ObstacleConfig
from services.sim.cell_errors import draw_errors
from services.sim.config import ContactConfig, SimConfig
from services.sim.physics import CellPhysics


@pytest.mark.parametrize("support", ["corners", "uniform"])
@pytest.mark.parametrize("variant", ["A", "B", "C"])
def test_random_control_rollout_without_warnings(tmp_path, variant, support):
    cell = CellConfig(
        box=BoxConfig.model_validate({"variant": variant}),
        obstacles=(ObstacleConfig.rectangle(0.25, -0.15, 0.1, 0.3, yaw_rad=0.3),),
    )
    cfg = SimConfig(contact=ContactConfig.model_validate({"support_model": support}))
    physics = CellPhysics(cell, cfg, draw_errors(cfg.errors), tmp_path)
    rng = np.random.default_rng(3)
    home = np.array(cell.robot.home_joint_positions_rad)
    target = home.copy()
    for _ in range(int(1.0 / cfg.physics_timestep_s)):
        target = np.clip(target + rng.normal(0, 0.002, 6), home - 0.3, home + 0.3)
        physics.data.qfrc_applied[physics.box_dof[:2]] = rng.normal(0, 0.5, 2)  # nudge the box around
        physics.step(target, np.zeros(6))
    assert physics.warning_counts() == {}
    assert np.all(np.isfinite(physics.data.qpos))
    assert abs(physics.box_pose().x_m) < 0.1, "the box moved a little under the nudges"
    feet = physics.data.qpos[physics.supports.foot_qpos]
    assert np.all(np.abs(feet) < 0.001), "every support point stays on the table (no hop, no sinking)"


def test_arm_parts_touching_an_obstacle_or_the_table_are_collisions(tmp_path):
    from services.sim.cell_errors import no_errors
    from services.sim.scripted_push import InProcessArm

    cell = CellConfig(obstacles=(ObstacleConfig.rectangle(0.1, -0.1, 0.1, 0.1, height_m=0.1),))
    physics = CellPhysics(cell, SimConfig(), no_errors(), tmp_path)
    arm = InProcessArm.for_cell(physics)
    arm.move_l(np.array([0.1, -0.1, 0.25]), 0.25, 1.0)
    assert physics.contacts.arm_collisions() == []
    arm.move_l(np.array([0.1, -0.1, 0.05]), 0.1, 1.0)  # through the top of the 10 cm obstacle
    hits = physics.contacts.arm_collisions()
    assert any("obstacle0" in h and "pusher" in h for h in hits), hits
    arm.move_l(np.array([0.1, -0.1, 0.25]), 0.25, 1.0)
    arm.move_l(np.array([-0.2, -0.2, 0.25]), 0.25, 1.0)
    arm.move_l(np.array([-0.2, -0.2, -0.02]), 0.1, 1.0)  # the tip 2 cm into the table
    assert any("table" in h for h in physics.contacts.arm_collisions())
