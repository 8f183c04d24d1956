"""Requests the simulated cell serves: put the box back, render a frame now."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import SE2Pose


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
