"""Announcements of trained push-model artifacts (thesis 3.3)."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import Message


class ModelAnnouncement(Message):
    """The learner wrote a model artifact; planners may load it."""

    model_id: str = Field(min_length=1)
    architecture: str = Field(min_length=1, description="e.g. B0, N1, N2")
    artifact_path: str = Field(min_length=1)
    datasets: tuple[str, ...]
    validation_loss_se2: float = Field(ge=0)
