"""The MuJoCo cell: compile the generated MJCF, track joint targets with position + velocity servos, step it,
place the box and the obstacles, report the arm and the box. The box's supports and the process noise on them
are `box_supports.py`, what touches what `cell_contacts.py`. Nothing here knows about RTDE or the bus; `mujoco`
is imported only by these modules."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose
from services.sim.box_supports import BoxSupports
from services.sim.cell_contacts import CellContacts
from services.sim.cell_errors import CellErrors
from services.sim.config import SimConfig
from services.sim.world_xml import JOINT_NAMES, build_mjcf

SERVO_BANDWIDTH_RAD_S = 2 * math.pi * 10  # 10 Hz joint servo bandwidth: stiff like a position-controlled arm
SERVO_DAMPING_RATIO = 1.0
_WORLD_OBSTACLES = ("table",)
#: friction follows the support points over the table field every this many steps (8 ms at 2 ms steps)
FIELD_UPDATE_STEPS = 4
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
        self.box_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in BOX_JOINTS])
        self.box_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in BOX_JOINTS])
        arm_geoms = {m.geom(f"link{i}_geom").id for i in range(1, 7)} | {m.geom("pusher_base").id, m.geom("pusher").id}
        self._obstacle_geoms = np.array([m.geom(f"obstacle{i}").id for i in range(len(cell.obstacles))], dtype=int)
        world_geoms = {m.geom(n).id for n in _WORLD_OBSTACLES} | set(self._obstacle_geoms.tolist())
        self.contacts = CellContacts(m, self.data, arm_geoms, world_geoms, self._obstacle_geoms)
        self._obstacle_pos = m.geom_pos[self._obstacle_geoms].copy()  # as compiled (meshes are re-centred)
        self.obstacles_on_table = True
        if not sim.obstacles_on_table:
            self.place_obstacles(False)
        self.supports = BoxSupports(m, self.data, cell, sim, self.box_qpos, self.contacts.pusher_box_contact)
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
        self.contacts.new_state()

    # --- stepping ---------------------------------------------------------------------------------
    def step(self, q_target: np.ndarray, qd_target: np.ndarray) -> None:
        self.data.ctrl[self._pos_ctrl_at] = q_target
        self.data.ctrl[self._vel_ctrl_at] = qd_target
        mujoco.mj_step(self.model, self.data)
        self.contacts.new_state()
        self._steps += 1
        if self._steps % FIELD_UPDATE_STEPS == 0:
            self.supports.update_friction_field(force=False)
            self.supports.track_pushes(self.time_s)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self._qpos_at].copy()

    def arm_qd(self) -> np.ndarray:
        return self.data.qvel[self._qvel_at].copy()

    # --- what is on the table ---------------------------------------------------------------------------
    def place_obstacles(self, on_table: bool) -> None:
        """Put the cell's obstacles on the table, or take them away (under the floor, out of every contact and of
        the camera's view). Static geoms of the world body: moving them is a change of their model position."""
        offset = np.zeros(3) if on_table else np.array([0.0, 0.0, OBSTACLES_AWAY_Z_M])
        self.model.geom_pos[self._obstacle_geoms] = self._obstacle_pos + offset
        self.obstacles_on_table = on_table
        mujoco.mj_forward(self.model, self.data)
        self.contacts.new_state()

    def box_pose(self) -> SE2Pose:
        x, y, yaw = self.data.qpos[self.box_qpos]
        return SE2Pose.of(x, y, yaw)

    def reset_box(self, pose: SE2Pose) -> None:
        d = self.data
        d.qpos[self.box_qpos] = pose.as_tuple()
        d.qvel[self.box_dof] = 0.0
        self.supports.reset_feet()
        mujoco.mj_forward(self.model, d)
        self.contacts.new_state()
        self.supports.update_friction_field()

    def restart(self, box: SE2Pose, seed: int) -> None:
        """The cell as just built, but for the table's friction field: MuJoCo's state (time, solver warm start)
        and the step count from zero, the arm at home, the box at `box`, the per-push process noise drawn from
        `seed`. A benchmark run started so depends on its seed alone, not on what ran before it."""
        mujoco.mj_resetData(self.model, self.data)
        self._steps = 0
        self.supports.restart(seed)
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
