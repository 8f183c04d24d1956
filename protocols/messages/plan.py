"""Push plans produced by the planner (thesis 3.4)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import SE2Pose
from protocols.messages.push import PushSpec

PlanningStrategy = Literal["random", "directed", "steered", "chained"]


class Plan(Message):
    """A push plan: the pushes in order and the poses the model predicts after each."""

    plan_id: str = Field(min_length=1)
    strategy: PlanningStrategy
    start: SE2Pose
    goal: SE2Pose
    pushes: tuple[PushSpec, ...]
    predicted_poses: tuple[SE2Pose, ...] = Field(description="one per push: the pose after it")
    exact: bool
    planning_time_s: float = Field(ge=0)
