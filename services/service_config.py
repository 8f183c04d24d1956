"""The fields every service's lab_config block has, whatever the service."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class ServiceConfig(BaseModel):
    """Base of each service's config model (`services/<name>/config.py`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    module: str | None = Field(default=None, description="python module to run with -m; defaults to services.<name>")
    heartbeat_period_s: float = Field(default=0.5, gt=0, le=10, description="heartbeat publish period")
