"""Requests the simulated cell serves: put the box back, render a frame now."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import SE2Pose
from protocols.values import LabMetres, RotationComponent


class ResetObjectRequest(Message):
    """The simulated person who puts the box back: at `pose` (table frame), or at the configured start."""

    pose: SE2Pose | None = None
    reason: str = ""


class ResetObjectReply(Message):
    reset_count: int = Field(ge=1)
    pose: SE2Pose


class FrameRequest(Message):
    """Render and publish one camera frame now (a snapshot), independent of the frame rate."""

    purpose: str = ""


class FrameReply(Message):
    seq: int = Field(ge=0, description="seq of the frame published on sim/camera_frame")
    frame_stamp_ns: int = Field(ge=0)


class BoardPlacement(Message):
    """Show the calibration chessboard at a pose (table frame, rotation vector), or hide it."""

    visible: bool
    position_m: tuple[LabMetres, LabMetres, LabMetres] = (0.0, 0.0, -1.0)
    rotation_rad: tuple[RotationComponent, RotationComponent, RotationComponent] = (0.0, 0.0, 0.0)


class BoardPlaced(Message):
    visible: bool


class ObstaclesPlacement(Message):
    """The simulated person puts the cell's obstacles on the table, or takes them away."""

    on_table: bool


class ObstaclesPlaced(Message):
    on_table: bool
    obstacles_count: int = Field(ge=0)


class ContactReport(Message):
    """Evaluation only: where the pusher first touched the box (box frame), an arm part other than the pusher
    that came within touching distance of it (which must never happen), or the box touching an obstacle."""

    kind: str = Field(description="pusher_box | arm_box | box_obstacle")
    geom: str
    point_box_m: tuple[LabMetres, LabMetres] = (0.0, 0.0)
    box_pose: SE2Pose
