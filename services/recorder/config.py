"""The `[services.recorder]` block."""

from __future__ import annotations

from pydantic import Field

from services.service_config import ServiceConfig


class RecorderConfig(ServiceConfig):
    chunk_size_bytes: int = Field(
        default=256 * 1024, ge=1024, description="MCAP chunk size before it is closed"
    )
    flush_period_s: float = Field(
        default=1.0, gt=0, le=60, description="longest a message waits in memory: what a SIGKILL can lose"
    )


CONFIG_MODEL = RecorderConfig
