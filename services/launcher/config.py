"""The `[launcher]` block of a lab_config file."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class LauncherConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    startup_timeout_s: float = Field(default=30.0, gt=0, description="first heartbeat must come within this")
    heartbeat_timeout_s: float = Field(default=2.0, gt=0, description="silence after which a service is hung")
    restart_backoff_initial_s: float = Field(default=0.2, ge=0, description="wait before the first restart")
    restart_backoff_max_s: float = Field(default=5.0, ge=0, description="cap of the doubling back-off")
    restart_limit_count: int = Field(default=5, ge=0, description="restarts allowed within restart_window_s")
    restart_window_s: float = Field(default=60.0, gt=0)
    stable_after_s: float = Field(default=10.0, gt=0, description="running this long resets the back-off")
    stop_timeout_s: float = Field(default=5.0, gt=0, description="SIGTERM grace before SIGKILL")
    status_period_s: float = Field(default=0.5, gt=0, description="service_status publish period")
