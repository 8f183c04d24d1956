"""One push cycle run in-process, without any protocol: the reference the RTDE path is benchmarked against,
and the way physics tests push the box. Waypoints follow thesis 4.1.1 (Start -> Target -> Retreat)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from protocols.se2 import SE2Pose, tool_down_pose_in_base
from services.sim import ur_kinematics as kin
from services.sim.controller import SimController
from services.sim.motion import ArmController, JointMove, LinearMove
from services.sim.physics import CellPhysics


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
        """Above-start, Start, Target, Retreat (x, y, z) in the table frame; Retreat is straight above Start
        (thesis 4.1.1), high enough for a clear camera view."""
        d = np.array([math.cos(self.direction_rad), math.sin(self.direction_rad)])
        c = np.array([self.contact_x_m, self.contact_y_m])
        start = c - self.setback_m * d
        target = c + self.distance_m * d
        above = np.array([*start, self.retreat_height_m])
        return above, np.array([*start, self.height_m]), np.array([*target, self.height_m]), above.copy()


class InProcessArm:
    """The simulated controller and the physics stepped together in this process, with no protocol between
    them: the same code path as the sim service, minus RTDE and the bus."""

    def __init__(
        self,
        physics: CellPhysics,
        dh: kin.DH,
        tcp: np.ndarray,
        base: SE2Pose,
        base_height_m: float,
        control_period_s: float = 0.008,
    ) -> None:
        self.physics = physics
        self.controller = SimController(dh, physics.arm_q())
        self.controller.arm.tcp = np.array(tcp, dtype=float)
        self.base, self.base_height_m = base, base_height_m
        self.dt = physics.sim.physics_timestep_s
        self.steps_per_tick = max(1, round(control_period_s / self.dt))
        self.contact_seen = False
        self.first_contact_box_m: tuple[float, float] | None = None
        self.last_contact_box_m: tuple[float, float] | None = None
        self._steps = 0
        #: called after every physics step when set (an evaluation watching the physics, e.g. for collisions)
        self.step_watch: Callable[[], None] | None = None

    @classmethod
    def for_cell(cls, physics: CellPhysics) -> InProcessArm:
        """The arm of the cell's configured robot model, told the nominal pusher TCP, at the cell's base pose."""
        r = physics.cell.robot
        return cls(physics, kin.MODELS[r.model], np.array(r.tcp_offset), r.base_pose, r.base_height_m)

    @property
    def arm(self) -> ArmController:
        return self.controller.arm

    def step_once(self) -> None:
        ph = self.physics
        tick = self._steps % self.steps_per_tick == 0
        q = self.controller.cycle(self.dt, ph.arm_q(), ph.arm_qd(), tick, self.steps_per_tick)
        ph.step(q, self.arm.qd)
        if self.step_watch is not None:
            self.step_watch()
        if tick and ph.contacts.pusher_box_contact():  # once per control period, as the sim service checks
            self.contact_seen = True
            point = ph.contacts.pusher_box_contact_point()
            if point is not None:
                self.first_contact_box_m = self.first_contact_box_m or point
                self.last_contact_box_m = point
        self._steps += 1

    def run(self, max_s: float = 30.0, settle_s: float = 0.2) -> None:
        dt = self.dt
        limit = self._steps + int(max_s / dt)
        while self.arm.busy and self._steps < limit:
            self.step_once()
        for _ in range(self.steps_per_tick + int(settle_s / dt)):  # finish the last segment, then settle
            self.step_once()

    def move_l(self, point_table: np.ndarray, speed: float, accel: float, settle_s: float = 0.2) -> None:
        pose = np.array(tool_down_pose_in_base(tuple(point_table), self.base, self.base_height_m))
        self.arm.start(LinearMove(self.arm.dh, self.arm.tcp, self.arm.q, pose, speed, accel, self.arm.limit_rad))
        self.run(settle_s=settle_s)

    def move_j(self, q: np.ndarray, speed: float = 1.05, accel: float = 1.4) -> None:
        self.arm.start(JointMove(self.arm.q, q, speed, accel))
        self.run()

    def push(self, push: TablePush) -> tuple[SE2Pose, SE2Pose]:
        """Transit above Start, down, push through, retreat up; return the box pose before and after."""
        self.first_contact_box_m = self.last_contact_box_m = None
        before = self.physics.box_pose()
        above, start, target, retreat = push.waypoints_table()
        self.move_l(above, push.transit_speed_m_s, push.accel_m_s2)
        self.move_l(start, push.transit_speed_m_s, push.accel_m_s2)
        self.move_l(target, push.speed_m_s, push.accel_m_s2)
        self.move_l(retreat, push.transit_speed_m_s, push.accel_m_s2)
        return before, self.physics.box_pose()
