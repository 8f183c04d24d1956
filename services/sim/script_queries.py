"""The control script's commands that answer from the arm's model without moving it: the TCP offset, forward
and inverse kinematics, limit checks, joint torques, poseTrans, isSteady, and those accepted without effect.
Pure: they read and write the script's registers."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.sim import ur_kinematics as kin
from services.sim.motion import ArmController, MotionFault
from services.sim.script_registers import CommandRefused, ScriptRegisters

#: the UR's joint range for inverse kinematics
UR_IK_LIMIT_RAD = 2 * np.pi


def ik_or_none(arm: ArmController, pose: np.ndarray, near: np.ndarray) -> np.ndarray | None:
    """The joint solution nearest `near` for a TCP pose, within the UR's +-2 pi; None if none or not finite."""
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(near))):
        return None
    return kin.inverse_near(arm.dh, kin.pose_to_matrix(pose), near, arm.tcp, UR_IK_LIMIT_RAD)


def ik(arm: ArmController, pose: np.ndarray, near: np.ndarray) -> np.ndarray:
    """`ik_or_none`, or a MotionFault (the script stops) when there is none."""
    q = ik_or_none(arm, pose, near)
    if q is None:
        raise MotionFault(f"inverse kinematics failed for pose {np.round(pose, 4).tolist()}")
    return q


@dataclass
class ScriptQueries:
    io: ScriptRegisters
    arm: ArmController
    actual_q: Callable[[], np.ndarray]

    def set_tcp(self) -> None:
        self.arm.tcp = self.io.in_doubles(0, 6)

    def get_tcp_offset(self) -> None:
        self.io.out_doubles(self.arm.tcp)

    def fk_default(self) -> None:
        self.io.out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, self.actual_q(), self.arm.tcp)))

    def fk_args(self) -> None:
        """ur_rtde 1.6.5 sends q alone (recipe 6) when the TCP argument is empty or all zero, and q with the TCP
        (recipe 12) otherwise; the script reads the TCP from registers 6-11 either way, so after a q-only package
        they hold stale values (a real controller would compute with those). The simulated controller answers what
        the client means: the TCP offset that came with q, else the active TCP."""
        q = self.io.in_doubles(0, 6)
        tcp = self.io.in_doubles(6, 6) if self.io.sent_with_command(6, 6) else self.arm.tcp
        if not np.all(np.isfinite(tcp)):
            raise CommandRefused(f"getForwardKinematics: tcp_offset is not finite ({tcp.tolist()})")
        self.io.out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, q, tcp)))

    def flange_pose(self) -> None:
        self.io.out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, self.actual_q())))

    def ik_default(self) -> None:
        self.io.out_doubles(ik(self.arm, self.io.in_doubles(0, 6), self.actual_q()))

    def ik_args(self) -> None:
        self.io.out_doubles(ik(self.arm, self.io.in_doubles(0, 6), self.io.in_doubles(6, 6)))

    def ik_has_solution_default(self) -> None:
        self.io.out_int(1, int(ik_or_none(self.arm, self.io.in_doubles(0, 6), self.actual_q()) is not None))

    def ik_has_solution_args(self) -> None:
        self.io.out_int(1, int(ik_or_none(self.arm, self.io.in_doubles(0, 6), self.io.in_doubles(6, 6)) is not None))

    def pose_within_limits(self) -> None:
        self.io.out_int(1, int(ik_or_none(self.arm, self.io.in_doubles(0, 6), self.actual_q()) is not None))

    def joints_within_limits(self) -> None:
        q = self.io.in_doubles(0, 6)
        self.io.out_int(1, int(bool(np.all(np.isfinite(q)) and np.all(np.abs(q) <= self.arm.limit_rad))))

    def joint_torques(self) -> None:  # position-controlled: report zero external torque
        self.io.out_doubles(np.zeros(6))

    def pose_trans(self) -> None:
        p_from, p_from_to = self.io.in_doubles(0, 6), self.io.in_doubles(6, 6)
        self.io.out_doubles(kin.matrix_to_pose(kin.pose_to_matrix(p_from) @ kin.pose_to_matrix(p_from_to)))

    def is_steady(self) -> None:
        self.io.out_int(1, int(not self.arm.busy))

    def accepted(self) -> None:
        pass
