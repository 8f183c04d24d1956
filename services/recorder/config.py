"""The `[services.recorder]` block."""

from __future__ import annotations

from pydantic import Field

from lab_config.service_block import ServiceConfig


class RecorderConfig(ServiceConfig):
    chunk_size_bytes: int = Field(
        default=256 * 1024, ge=1024, le=64 << 20, description="MCAP chunk size before it is closed"
    )
    flush_period_s: float = Field(
        default=1.0, gt=0, le=60, description="longest a message waits in memory: what a SIGKILL can lose"
    )

    max_file_bytes: int = Field(
        default=1 << 30,
        ge=1 << 20,
        le=1 << 40,
        description="start the next <session>.<n>.mcap past this size: the writer keeps every chunk's index in "
        "memory until the file ends (about 2 MB per 1000 pushes); 1 GiB is ~5,000 pushes here",
    )
    stop_quiet_s: float = Field(
        default=0.3, gt=0, le=10, description="on stop, keep recording until nothing arrived for this long"
    )
    stop_drain_max_s: float = Field(default=2.0, gt=0, le=60, description="but never longer than this")


CONFIG_MODEL = RecorderConfig
