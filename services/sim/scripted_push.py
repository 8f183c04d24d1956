"""One push cycle run in-process, without any protocol: the reference the RTDE path is benchmarked against,
and the way physics tests push the box. Waypoints follow thesis 4.1.1 (Start -> Target -> Retreat)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.sim import ur_kinematics as kin
from services.sim.motion import ArmController, JointMove, LinearMove
from services.sim.physics import BoxPose, CellPhysics

DOWN_ROTVEC = (0.0, math.pi, 0.0)  # tool z pointing at the table


@dataclass(frozen=True)
class TablePush:
    """A straight push in the table frame: the pusher passes `contact_xy_m` heading `direction_rad`."""

    contact_x_m: float
    contact_y_m: float
    direction_rad: float
    distance_m: float = 0.03
    setback_m: float = 0.03
    height_m: float = 0.02
    retreat_height_m: float = 0.25
    speed_m_s: float = 0.02
    transit_speed_m_s: float = 0.25
    accel_m_s2: float = 1.0

    def waypoints_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Above-start, Start, Target, Retreat (x, y, z) in the table frame."""
        d = np.array([math.cos(self.direction_rad), math.sin(self.direction_rad)])
        c = np.array([self.contact_x_m, self.contact_y_m])
        start = c - self.setback_m * d
        target = c + self.distance_m * d
        above = np.array([*start, self.retreat_height_m])
        return above, np.array([*start, self.height_m]), np.array([*target, self.height_m]), above.copy()


def table_to_base_pose(point_table: np.ndarray, base_in_table_m: tuple[float, float, float]) -> np.ndarray:
    """TCP pose in the robot base frame for a table-frame point, tool pointing down (base axes = table axes)."""
    p = np.asarray(point_table) - np.array(base_in_table_m)
    return np.array([*p, *DOWN_ROTVEC])


class InProcessArm:
    """Steps an ArmController and the physics together, one physics step per control step."""

    def __init__(
        self, physics: CellPhysics, dh: kin.DH, tcp: np.ndarray, base_offset_m: tuple[float, float, float]
    ):
        self.physics = physics
        self.arm = ArmController(dh, physics.arm_q(), tcp=np.array(tcp, dtype=float))
        self.base_offset_m = base_offset_m
        self.contact_seen = False

    def run(self, max_s: float = 30.0) -> None:
        dt = self.physics.cfg.physics_timestep_s
        steps = 0
        while self.arm.busy and steps * dt < max_s:
            q = self.arm.step(dt)
            self.physics.step(q, self.arm.qd)
            self.contact_seen = self.contact_seen or self.physics.pusher_box_contact()
            steps += 1
        for _ in range(int(0.2 / dt)):  # settle
            self.physics.step(self.arm.q, np.zeros(6))

    def move_l(self, point_table: np.ndarray, speed: float, accel: float) -> None:
        pose = table_to_base_pose(point_table, self.base_offset_m)
        self.arm.start(
            LinearMove(self.arm.dh, self.arm.tcp, self.arm.q, pose, speed, accel, self.arm.limit_rad)
        )
        self.run()

    def move_j(self, q: np.ndarray, speed: float = 1.05, accel: float = 1.4) -> None:
        self.arm.start(JointMove(self.arm.q, q, speed, accel))
        self.run()

    def push(self, push: TablePush) -> tuple[BoxPose, BoxPose]:
        """Transit above Start, down, push through, retreat up; return the box pose before and after."""
        before = self.physics.box_pose()
        above, start, target, retreat = push.waypoints_table()
        self.move_l(above, push.transit_speed_m_s, push.accel_m_s2)
        self.move_l(start, push.transit_speed_m_s, push.accel_m_s2)
        self.move_l(target, push.speed_m_s, push.accel_m_s2)
        self.move_l(np.array([*target[:2], push.retreat_height_m]), push.transit_speed_m_s, push.accel_m_s2)
        return before, self.physics.box_pose()
