"""Object localisation results and the queries that ask for them."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import SE2Pose

PoseSource = Literal["camera", "ground_truth", "replay"]


class ObjectPose(Message):
    """Where an object is, in the table frame."""

    object_id: str = "box"
    frame: Literal["table"] = "table"
    pose: SE2Pose
    quality: float = Field(ge=0.0, le=1.0, description="1 = all tag corners seen and consistent")
    settled: bool = False
    source: PoseSource = "camera"


class LocalizeRequest(Message):
    """Ask for a settled pose: consecutive estimates must agree before the answer is given."""

    object_id: str = "box"
    settle_timeout_s: float = Field(default=5.0, gt=0)
