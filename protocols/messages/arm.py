"""State of the arm as the robot controller reads it over RTDE."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import Pose3D
from protocols.values import JointAngle, JointSpeed


class ArmState(Message):
    """One sample of the arm's state (robot base frame)."""

    joint_positions_rad: tuple[JointAngle, JointAngle, JointAngle, JointAngle, JointAngle, JointAngle]
    joint_velocities_rad_s: tuple[JointSpeed, JointSpeed, JointSpeed, JointSpeed, JointSpeed, JointSpeed]
    tcp_pose: Pose3D = Field(description="actual TCP pose in the robot base frame")
    robot_mode: int = Field(ge=-1, le=8, description="UR robot mode (-1 no controller ... 7 RUNNING, 8 updating)")
    safety_mode: int = Field(ge=1, le=13, description="UR safety mode, 1 = NORMAL, 3 = PROTECTIVE_STOP")
    protective_stop: bool
    program_running: bool
    steady: bool = True


class ParkRequest(Message):
    """Move the arm to its park point, clear of the table and of the camera's view of it."""

    reason: str = ""


class ParkReply(Message):
    ok: bool
    reason: str = ""
