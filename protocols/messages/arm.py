"""State of the arm as the robot controller reads it over RTDE."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import Pose3D

SixFloats = tuple[float, float, float, float, float, float]


class ArmState(Message):
    """One sample of the arm's state (robot base frame)."""

    joint_positions_rad: SixFloats
    joint_velocities_rad_s: SixFloats
    tcp_pose: Pose3D = Field(description="actual TCP pose in the robot base frame")
    robot_mode: int = Field(description="UR robot mode, 7 = RUNNING")
    safety_mode: int = Field(description="UR safety mode, 1 = NORMAL, 3 = PROTECTIVE_STOP")
    protective_stop: bool
    program_running: bool
    steady: bool = True
