"""The box's support points and the process noise on them, push by push (mujoco-pushing-facts.md): each foot
pressed onto the table with its load (statics, varied per push), its friction from the table's friction field
where it stands times the push's factor, the pusher's friction and tip offset of the push. A push ends when the
pusher has not touched the box for PUSH_GAP_S; the next push meets fresh draws."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from lab_config.cell import CellConfig
from services.sim.config import SimConfig
from services.sim.process_noise import ProcessNoise, PushDraw
from services.sim.support_loads import STANDARD_GRAVITY_M_S2, statics_loads, vary_loads
from services.sim.world_xml import box_support_points

#: a push ends when the pusher has not touched the box for this long; the next push meets fresh draws
PUSH_GAP_S = 0.3


class BoxSupports:
    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, cell: CellConfig, sim: SimConfig, box_qpos: np.ndarray,
        pusher_touches_box: Callable[[], bool],
    ) -> None:  # fmt: skip
        self.model, self.data, self.sim = model, data, sim
        self.box_qpos = box_qpos
        self.pusher_touches_box = pusher_touches_box
        self.points_m = box_support_points(cell, sim)
        mass, com = cell.box.mass_and_com()
        self.nominal_loads_n = statics_loads(self.points_m, mass * STANDARD_GRAVITY_M_S2, com)
        n = len(self.points_m)
        self.foot_geoms = np.array([model.geom(f"foot{i}").id for i in range(n)])
        self.foot_qpos = np.array([model.jnt_qposadr[model.joint(f"foot{i}_z").id] for i in range(n)])
        self.foot_dof = np.array([model.jnt_dofadr[model.joint(f"foot{i}_z").id] for i in range(n)])
        self.foot_act = np.array([model.actuator(f"foot{i}_load").id for i in range(n)])
        self.loads_n = self.nominal_loads_n.copy()
        self.noise = ProcessNoise(sim.noise, n)
        self.pusher_geom = model.geom("pusher").id
        self._pusher_pos0 = model.geom_pos[self.pusher_geom].copy()
        self._pair = model.pair("pusher_box").id
        self._table_factor = 1.0
        self._field_at: np.ndarray | None = None  # box pose at the last friction-field update
        self.restart(None)

    def restart(self, seed: int | None) -> None:
        """No push under way; the per-push draws from `seed` (None: go on with the current draws' stream)."""
        if seed is not None:
            self.noise.reseed(seed)
        self._field_at = None
        self._in_push = False
        self._last_touch_s = -np.inf
        self.push_draw = self._apply_draw(self.noise.next_push())

    def reset_feet(self) -> None:
        self.data.qpos[self.foot_qpos] = 0.0
        self.data.qvel[self.foot_dof] = 0.0

    def _set_loads(self, loads_n: np.ndarray) -> None:
        """Each foot is pressed onto the table with its load."""
        self.loads_n = np.array(loads_n, dtype=float)
        self.data.ctrl[self.foot_act] = -self.loads_n

    def _apply_draw(self, draw: PushDraw) -> PushDraw:
        sim, m = self.sim, self.model
        std = sim.noise.support_pressure_std_ratio if sim.noise.support_pressure_enabled else 0.0
        self._set_loads(vary_loads(self.nominal_loads_n, self.points_m, std, draw.load_noise))
        mu = sim.contact.pusher_friction_ratio * draw.pusher_friction_factor
        m.pair_friction[self._pair, 0:2] = mu
        m.geom_pos[self.pusher_geom, 0:2] = self._pusher_pos0[0:2] + np.array(draw.tip_offset_m)
        self._table_factor = draw.table_friction_factor
        self.update_friction_field()
        return draw

    def update_friction_field(self, force: bool = True) -> None:
        """Each support point's friction from the table's field where it stands, times this push's factor and the
        table's wear. The periodic update (`force` False) follows the box as it slides (the wear counts that path)
        and is skipped while the box has not moved: the same feet, the same values. A forced update (the box put
        somewhere) slides nothing."""
        d = self.data
        where = d.qpos[self.box_qpos]
        if not force and self._field_at is not None:
            if np.array_equal(where, self._field_at):
                return
            if self.sim.noise.friction_wear_enabled:
                self.noise.wear.slide(float(np.linalg.norm(where[:2] - self._field_at[:2])))
        self._field_at = where.copy()
        points = d.geom_xpos[self.foot_geoms, :2]
        wear = self.noise.wear.factor() if self.sim.noise.friction_wear_enabled else 1.0
        factors = self.noise.field.factor(points) * self._table_factor * wear
        self.model.geom_friction[self.foot_geoms, 0] = self.sim.contact.table_friction_ratio * factors

    def track_pushes(self, time_s: float) -> None:
        """Called every few steps: a push that ended gets the next push's draws."""
        if self.pusher_touches_box():
            self._last_touch_s = time_s
            self._in_push = True
        elif self._in_push and time_s - self._last_touch_s > PUSH_GAP_S:
            self._in_push = False
            self.push_draw = self._apply_draw(self.noise.next_push())
