"""The MuJoCo cell: compile the generated MJCF, track joint targets with position + velocity servos, report
the arm, the box and contacts. Nothing here knows about RTDE or the bus. Import `mujoco` only via this module."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from services.sim.cell_errors import CellErrors
from services.sim.config import SimConfig
from services.sim.world_xml import JOINT_NAMES, build_mjcf

SERVO_BANDWIDTH_RAD_S = 2 * math.pi * 10  # 10 Hz joint servo bandwidth: stiff like a position-controlled arm
SERVO_DAMPING_RATIO = 1.0
_WORLD_OBSTACLES = ("table",)


@dataclass(frozen=True)
class BoxPose:
    x_m: float
    y_m: float
    yaw_rad: float
    tilt_rad: float


class CellPhysics:
    def __init__(self, cfg: SimConfig, errors: CellErrors, asset_dir: Path) -> None:
        self.cfg = cfg
        self.xml = build_mjcf(cfg, errors, asset_dir)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in JOINT_NAMES])
        self.arm_dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in JOINT_NAMES])
        self.pos_act = np.array([m.actuator(f"{j}_pos").id for j in JOINT_NAMES])
        self.vel_act = np.array([m.actuator(f"{j}_vel").id for j in JOINT_NAMES])
        self.box_qpos = np.array(
            [m.jnt_qposadr[m.joint(n).id] for n in ("box_x", "box_y", "box_z", "box_yaw", "box_tilt_x", "box_tilt_y")]
        )
        self.box_dof = np.array(
            [m.jnt_dofadr[m.joint(n).id] for n in ("box_x", "box_y", "box_z", "box_yaw", "box_tilt_x", "box_tilt_y")]
        )
        self.box_body = m.body("box").id
        self._arm_geoms = {m.geom(f"link{i}_geom").id for i in range(1, 7)} | {
            m.geom("pusher_base").id,
            m.geom("pusher").id,
        }
        self._world_geoms = {m.geom(n).id for n in _WORLD_OBSTACLES} | {
            m.geom(f"obstacle{i}").id for i in range(len(cfg.obstacles))
        }
        self._is_arm = np.zeros(m.ngeom, dtype=bool)
        self._is_arm[list(self._arm_geoms)] = True
        self._is_world = np.zeros(m.ngeom, dtype=bool)
        self._is_world[list(self._world_geoms)] = True
        self.pusher_geom = m.geom("pusher").id
        self.box_geom = m.geom("box_geom").id
        self.set_arm(np.array(cfg.home_joint_positions_rad))
        self.reset_box(cfg.box.start_x_m, cfg.box.start_y_m, cfg.box.start_yaw_rad)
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

    # --- stepping ---------------------------------------------------------------------------------
    def step(self, q_target: np.ndarray, qd_target: np.ndarray) -> None:
        self.data.ctrl[self.pos_act] = q_target
        self.data.ctrl[self.vel_act] = qd_target
        mujoco.mj_step(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.arm_qpos].copy()

    def arm_qd(self) -> np.ndarray:
        return self.data.qvel[self.arm_dof].copy()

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

    def pusher_box_contact(self) -> bool:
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
    def box_pose(self) -> BoxPose:
        d = self.data
        rot = d.xmat[self.box_body].reshape(3, 3)
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        tilt = math.acos(max(-1.0, min(1.0, rot[2, 2])))
        x, y = d.xpos[self.box_body][:2]
        return BoxPose(float(x), float(y), yaw, tilt)

    def reset_box(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        self.data.qpos[self.box_qpos] = (x_m, y_m, 0.0, yaw_rad, 0.0, 0.0)
        self.data.qvel[self.box_dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def warning_counts(self) -> dict[str, int]:
        out = {}
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            n = int(self.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out
