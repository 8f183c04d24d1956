"""The MuJoCo cell: compile the generated MJCF, track joint targets with position + velocity servos, press the
box's support points onto the table with their loads, apply the process noise push by push, report the arm, the
box and contacts. Nothing here knows about RTDE or the bus. Import `mujoco` only via this module."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose
from services.sim.cell_errors import CellErrors
from services.sim.config import SimConfig
from services.sim.process_noise import ProcessNoise, PushDraw
from services.sim.support_loads import STANDARD_GRAVITY_M_S2, statics_loads, vary_loads
from services.sim.world_xml import JOINT_NAMES, box_support_points, build_mjcf

SERVO_BANDWIDTH_RAD_S = 2 * math.pi * 10  # 10 Hz joint servo bandwidth: stiff like a position-controlled arm
SERVO_DAMPING_RATIO = 1.0
_WORLD_OBSTACLES = ("table",)
#: friction follows the support points over the table field every this many steps (8 ms at 2 ms steps)
FIELD_UPDATE_STEPS = 4
#: a push ends when the pusher has not touched the box for this long; the next push meets fresh draws
PUSH_GAP_S = 0.3
BOX_JOINTS = ("box_x", "box_y", "box_yaw")
#: where obstacles that are off the table wait: far under the floor
OBSTACLES_AWAY_Z_M = -3.0


class CellPhysics:
    def __init__(self, cell: CellConfig, sim: SimConfig, errors: CellErrors, asset_dir: Path) -> None:
        self.cell, self.sim = cell, sim
        self.xml = build_mjcf(cell, sim, errors, asset_dir)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._steps = 0
        m = self.model
        self.arm_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in JOINT_NAMES])
        self.arm_dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in JOINT_NAMES])
        self.pos_act = np.array([m.actuator(f"{j}_pos").id for j in JOINT_NAMES])
        self.vel_act = np.array([m.actuator(f"{j}_vel").id for j in JOINT_NAMES])
        # the same indices as slices where they are contiguous (they are in the generated world): the hot path
        # reads and writes them every physics step, and a slice costs a third of an index array
        self._qpos_at, self._qvel_at = _contiguous(self.arm_qpos), _contiguous(self.arm_dof)
        self._pos_ctrl_at, self._vel_ctrl_at = _contiguous(self.pos_act), _contiguous(self.vel_act)
        self._contact_memo = (-1, False)  # (step, pusher touches box) of the last check
        self.box_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in BOX_JOINTS])
        self.box_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in BOX_JOINTS])
        self.box_body = m.body("box").id
        self._arm_geoms = {m.geom(f"link{i}_geom").id for i in range(1, 7)} | {
            m.geom("pusher_base").id,
            m.geom("pusher").id,
        }
        self._world_geoms = {m.geom(n).id for n in _WORLD_OBSTACLES} | {
            m.geom(f"obstacle{i}").id for i in range(len(cell.obstacles))
        }
        self._obstacle_geoms = np.array([m.geom(f"obstacle{i}").id for i in range(len(cell.obstacles))], dtype=int)
        self._obstacle_pos = m.geom_pos[self._obstacle_geoms].copy()  # as compiled (meshes are re-centred)
        self.obstacles_on_table = True
        if not sim.obstacles_on_table:
            self.place_obstacles(False)
        self._is_arm = np.zeros(m.ngeom, dtype=bool)
        self._is_arm[list(self._arm_geoms)] = True
        self._is_world = np.zeros(m.ngeom, dtype=bool)
        self._is_world[list(self._world_geoms)] = True
        self.pusher_geom = m.geom("pusher").id
        self.box_geom = m.geom("box_geom").id
        self._init_supports()
        self.noise = ProcessNoise(sim.noise, len(self.support_points_m))
        self._pusher_pos0 = m.geom_pos[self.pusher_geom].copy()
        self._pair = m.pair("pusher_box").id
        self._last_touch_s = -np.inf
        self._in_push = False
        self._field_at: np.ndarray | None = None  # box pose at the last friction-field update
        self.push_draw = self._apply_draw(self.noise.next_push())
        self.set_arm(np.array(cell.robot.home_joint_positions_rad))
        self.reset_box(cell.box.start_pose)
        self._tune_servos()

    # --- servos -----------------------------------------------------------------------------------
    def _tune_servos(self) -> None:
        """kp = I w^2, kv = 2 zeta I w, with I the joint's inertia (armature included) at the home pose."""
        m, d = self.model, self.data
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        for i, dof in enumerate(self.arm_dof):
            inertia = full[dof, dof]
            kp = inertia * SERVO_BANDWIDTH_RAD_S**2
            kv = 2 * SERVO_DAMPING_RATIO * inertia * SERVO_BANDWIDTH_RAD_S
            a, b = self.pos_act[i], self.vel_act[i]
            m.actuator_gainprm[a, 0], m.actuator_biasprm[a, 1] = kp, -kp
            m.actuator_gainprm[b, 0], m.actuator_biasprm[b, 2] = kv, -kv

    def set_arm(self, q: np.ndarray) -> None:
        self.data.qpos[self.arm_qpos] = q
        self.data.qvel[self.arm_dof] = 0.0
        self.data.ctrl[self.pos_act] = q
        self.data.ctrl[self.vel_act] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._contact_memo = (-1, False)

    # --- support points and process noise ---------------------------------------------------------------
    def _init_supports(self) -> None:
        m = self.model
        self.support_points_m = box_support_points(self.cell, self.sim)
        mass, com = self.cell.box.mass_and_com()
        self.nominal_loads_n = statics_loads(self.support_points_m, mass * STANDARD_GRAVITY_M_S2, com)
        n = len(self.support_points_m)
        self.foot_geoms = np.array([m.geom(f"foot{i}").id for i in range(n)])
        self.foot_qpos = np.array([m.jnt_qposadr[m.joint(f"foot{i}_z").id] for i in range(n)])
        self.foot_dof = np.array([m.jnt_dofadr[m.joint(f"foot{i}_z").id] for i in range(n)])
        self.foot_act = np.array([m.actuator(f"foot{i}_load").id for i in range(n)])
        self.support_loads_n = self.nominal_loads_n.copy()

    def _set_loads(self, loads_n: np.ndarray) -> None:
        """Each foot is pressed onto the table with its load."""
        self.support_loads_n = np.array(loads_n, dtype=float)
        self.data.ctrl[self.foot_act] = -self.support_loads_n

    def _apply_draw(self, draw: PushDraw) -> PushDraw:
        sim, m = self.sim, self.model
        std = sim.noise.support_pressure_std_ratio if sim.noise.support_pressure_enabled else 0.0
        self._set_loads(vary_loads(self.nominal_loads_n, self.support_points_m, std, draw.load_noise))
        mu = sim.contact.pusher_friction_ratio * draw.pusher_friction_factor
        m.pair_friction[self._pair, 0:2] = mu
        m.geom_pos[self.pusher_geom, 0:2] = self._pusher_pos0[0:2] + np.array(draw.tip_offset_m)
        self._table_factor = draw.table_friction_factor
        self._update_friction_field()
        return draw

    def _update_friction_field(self, force: bool = True) -> None:
        """Each support point's friction from the table's field where it stands, times this push's factor. The
        periodic update (`force` False) is skipped while the box has not moved: the same feet, the same values."""
        d = self.data
        where = d.qpos[self.box_qpos]
        if not force and self._field_at is not None and np.array_equal(where, self._field_at):
            return
        self._field_at = where.copy()
        points = d.geom_xpos[self.foot_geoms, :2]
        factors = self.noise.field.factor(points) * self._table_factor
        self.model.geom_friction[self.foot_geoms, 0] = self.sim.contact.table_friction_ratio * factors

    def _track_pushes(self) -> None:
        if self.pusher_box_contact():
            self._last_touch_s = self.time_s
            self._in_push = True
        elif self._in_push and self.time_s - self._last_touch_s > PUSH_GAP_S:
            self._in_push = False
            self.push_draw = self._apply_draw(self.noise.next_push())

    # --- stepping ---------------------------------------------------------------------------------
    def step(self, q_target: np.ndarray, qd_target: np.ndarray) -> None:
        self.data.ctrl[self._pos_ctrl_at] = q_target
        self.data.ctrl[self._vel_ctrl_at] = qd_target
        mujoco.mj_step(self.model, self.data)
        self._steps += 1
        if self._steps % FIELD_UPDATE_STEPS == 0:
            self._update_friction_field(force=False)
            self._track_pushes()

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self._qpos_at].copy()

    def arm_qd(self) -> np.ndarray:
        return self.data.qvel[self._qvel_at].copy()

    # --- contacts ---------------------------------------------------------------------------------
    def arm_collisions(self) -> list[str]:
        """Names of 'arm part - world' pairs in contact (table, obstacles): a protective stop each."""
        d = self.data
        if d.ncon == 0:
            return []
        geoms = d.contact.geom  # (ncon, 2), vectorised: this runs every physics step
        touching = d.contact.dist < 0
        arm = self._is_arm[geoms]
        world = self._is_world[geoms]
        hit = touching & ((arm[:, 0] & world[:, 1]) | (arm[:, 1] & world[:, 0]))
        if not hit.any():
            return []
        m = self.model
        return [f"{m.geom(int(a)).name}-{m.geom(int(b)).name}" for a, b in geoms[hit]]

    def place_obstacles(self, on_table: bool) -> None:
        """Put the cell's obstacles on the table, or take them away (under the floor, out of every contact and of
        the camera's view). Static geoms of the world body: moving them is a change of their model position."""
        offset = np.zeros(3) if on_table else np.array([0.0, 0.0, OBSTACLES_AWAY_Z_M])
        self.model.geom_pos[self._obstacle_geoms] = self._obstacle_pos + offset
        self.obstacles_on_table = on_table
        mujoco.mj_forward(self.model, self.data)

    def box_obstacle_contact(self) -> bool:
        """Whether the box touches an obstacle now (evaluation: a planned path that hit one)."""
        d = self.data
        if d.ncon == 0 or not len(self._obstacle_geoms):
            return False
        g = d.contact.geom
        box = (g == self.box_geom).any(axis=1)
        obstacle = np.isin(g, self._obstacle_geoms).any(axis=1)
        return bool((box & obstacle & (d.contact.dist < 0)).any())

    def pusher_tip_height_m(self) -> float:
        """Height of the pusher tip's centre above the table top."""
        return float(self.data.geom_xpos[self.pusher_geom, 2])  # the world origin is on the table top

    def pusher_box_contact(self) -> bool:
        """Whether the pusher touches the box now (computed once per physics step: the push tracker and the
        contact watcher both ask at each control tick)."""
        if self._contact_memo[0] == self._steps:
            return self._contact_memo[1]
        touching = self._pusher_touches_box()
        self._contact_memo = (self._steps, touching)
        return touching

    def _pusher_touches_box(self) -> bool:
        d = self.data
        if d.ncon == 0:
            return False
        g = d.contact.geom
        pair = ((g[:, 0] == self.pusher_geom) & (g[:, 1] == self.box_geom)) | (
            (g[:, 1] == self.pusher_geom) & (g[:, 0] == self.box_geom)
        )
        return bool((pair & (d.contact.dist < 0)).any())

    def arm_box_contacts(self, margin_m: float = 0.0) -> list[str]:
        """Arm parts other than the pusher stick within `margin_m` of the box (must never happen)."""
        m, d = self.model, self.data
        out = []
        for g in sorted(self._arm_geoms - {self.pusher_geom}):
            dist = mujoco.mj_geomDistance(m, d, g, self.box_geom, 0.05, None)
            if dist < margin_m:
                out.append(m.geom(g).name)
        return out

    def pusher_box_contact_point(self) -> tuple[float, float] | None:
        """Where the pusher touches the box, in the box frame (x, y), or None."""
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            if {int(c.geom1), int(c.geom2)} == {self.pusher_geom, self.box_geom}:
                rot = d.xmat[self.box_body].reshape(3, 3)
                local = rot.T @ (np.array(c.pos) - d.xpos[self.box_body])
                return float(local[0]), float(local[1])
        return None

    # --- the box ------------------------------------------------------------------------------------
    def box_pose(self) -> SE2Pose:
        x, y, yaw = self.data.qpos[self.box_qpos]
        return SE2Pose.of(x, y, yaw)

    def reset_box(self, pose: SE2Pose) -> None:
        d = self.data
        d.qpos[self.box_qpos] = pose.as_tuple()
        d.qvel[self.box_dof] = 0.0
        d.qpos[self.foot_qpos] = 0.0
        d.qvel[self.foot_dof] = 0.0
        mujoco.mj_forward(self.model, d)
        self._contact_memo = (-1, False)
        self._update_friction_field()

    def restart(self, box: SE2Pose, seed: int) -> None:
        """The cell as just built, but for the table's friction field: MuJoCo's state (time, solver warm start)
        and the step count from zero, the arm at home, the box at `box`, the per-push process noise drawn from
        `seed`. A benchmark run started so depends on its seed alone, not on what ran before it."""
        mujoco.mj_resetData(self.model, self.data)
        self._steps = 0
        self._field_at = None
        self.noise.reseed(seed)
        self._in_push = False
        self._last_touch_s = -np.inf
        self.push_draw = self._apply_draw(self.noise.next_push())
        self.set_arm(np.array(self.cell.robot.home_joint_positions_rad))
        self.reset_box(box)

    def warning_counts(self) -> dict[str, int]:
        out = {}
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            n = int(self.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out


def _contiguous(indices: np.ndarray) -> slice | np.ndarray:
    """`indices` as a slice when they are consecutive, else unchanged."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices
