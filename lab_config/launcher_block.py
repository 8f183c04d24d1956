"""The `[launcher]` block of a lab_config file: how the launcher supervises the services (it lives here, beside
the other lab-wide blocks, so lab_config needs nothing from services)."""

from __future__ import annotations

from pydantic import Field, model_validator

from lab_config.blocks import ConfigBlock
from protocols.keys import _NAME


class LauncherConfig(ConfigBlock):
    host_name: str = Field(
        default="local",
        pattern=_NAME.pattern,
        description="the launcher's own machine as the status table names it (services without `host` run here)",
    )
    startup_timeout_s: float = Field(default=30.0, gt=0, le=600, description="first heartbeat must come within this")
    heartbeat_timeout_s: float = Field(
        default=2.0, gt=0, le=60, description="silence after which a service is hung: >= 3 heartbeat periods"
    )
    restart_backoff_initial_s: float = Field(default=0.2, ge=0, le=60, description="wait before the first restart")
    restart_backoff_max_s: float = Field(default=5.0, ge=0, le=600, description="cap of the doubling back-off")
    restart_limit_count: int = Field(default=5, ge=0, le=1000, description="restarts allowed within restart_window_s")
    restart_window_s: float = Field(default=60.0, gt=0, le=86400)
    hub_reconnect_timeout_s: float = Field(
        default=15.0, gt=0, le=600,
        description="after a hub restart, each service's first heartbeat through the new hub must come within this "
        "(its client session reconnects first; 15 s covers a loaded 2-core machine)",
    )  # fmt: skip
    stable_after_s: float = Field(default=10.0, gt=0, le=3600, description="running this long resets the back-off")
    stop_timeout_s: float = Field(default=5.0, gt=0, le=120, description="SIGTERM grace before SIGKILL")
    status_period_s: float = Field(default=0.5, gt=0, le=10, description="service_status publish period")

    @model_validator(mode="after")
    def _backoff_in_order(self) -> LauncherConfig:
        if self.restart_backoff_initial_s > self.restart_backoff_max_s:
            raise ValueError(
                f"restart_backoff_initial_s ({self.restart_backoff_initial_s:g}) must not exceed "
                f"restart_backoff_max_s ({self.restart_backoff_max_s:g})"
            )
        return self
