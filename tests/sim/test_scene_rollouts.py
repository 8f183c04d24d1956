"""Every object variant steps a 1 s random-control rollout with no MuJoCo warning."""

from __future__ import annotations

import numpy as np
import pytest

from services.sim.cell_errors import draw_errors
from services.sim.config import BoxConfig, ObstacleConfig, SimConfig
from services.sim.physics import CellPhysics


@pytest.mark.parametrize("variant", ["A", "B", "C"])
def test_random_control_rollout_without_warnings(tmp_path, variant):
    cfg = SimConfig(
        box=BoxConfig(variant=variant),
        obstacles=(ObstacleConfig(x_m=0.25, y_m=-0.15, size_x_m=0.1, size_y_m=0.3),),
    )
    physics = CellPhysics(cfg, draw_errors(cfg.errors), tmp_path)
    rng = np.random.default_rng(3)
    home = np.array(cfg.home_joint_positions_rad)
    target = home.copy()
    for _ in range(int(1.0 / cfg.physics_timestep_s)):
        target = np.clip(target + rng.normal(0, 0.002, 6), home - 0.3, home + 0.3)
        physics.data.qfrc_applied[physics.box_dof[:2]] = rng.normal(0, 0.5, 2)  # nudge the box around
        physics.step(target, np.zeros(6))
    assert physics.warning_counts() == {}
    assert np.all(np.isfinite(physics.data.qpos))
    pose = physics.box_pose()
    assert pose.tilt_rad < 0.05, "the box stays flat on the table"
    assert physics.data.qpos[physics.box_qpos[2]] > -0.002, "the box does not sink into the table"
