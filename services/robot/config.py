"""The `[services.robot]` block: which arm to drive and how pushes become arm motion (thesis 4.1.1)."""

from __future__ import annotations

from pydantic import Field

from services.service_config import ServiceConfig


class RobotConfig(ServiceConfig):
    arm_host: str = Field(default="127.0.0.2", description="the UR controller's address (a sim or a real UR5)")
    rtde_frequency_hz: float = Field(default=-1.0, description="-1: ur_rtde picks 125 Hz (CB3) / 500 Hz (e)")
    arm_state_rate_hz: float = Field(default=10.0, gt=0, description="arm_state publish rate")
    tcp_offset_m: tuple[float, float, float] = Field(
        default=(0.0, 0.0, 0.192), description="pusher tip centre in the flange frame (0.2 m stick - 8 mm radius)"
    )
    pusher_radius_m: float = Field(default=0.008, gt=0, description="rounded stick (thesis 4.1)")
    base_in_table_m: tuple[float, float, float] = Field(
        default=(0.0, 0.48, 0.004), description="robot base origin in the table frame (cell calibration)"
    )
    base_yaw_in_table_rad: float = Field(default=0.0, description="rotation of the base frame about table z")
    table_length_m: float = Field(default=0.9, gt=0, description="along table x")
    table_width_m: float = Field(default=0.7, gt=0, description="along table y")
    table_margin_m: float = Field(default=0.02, ge=0, description="keep the pusher this far inside the edge")
    setback_m: float = Field(default=0.03, gt=0, description="Start lies this far before the approach point")
    push_height_m: float = Field(default=0.025, gt=0, description="pusher tip centre above the table")
    retreat_height_m: float = Field(default=0.25, gt=0, description="above Start: clear camera view (4.1.1)")
    transit_height_m: float = Field(default=0.22, gt=0, description="above the box (11.2 cm) and obstacles")
    push_speed_m_s: float = Field(default=0.02, gt=0, le=0.1, description="quasi-static: 1-3 cm/s")
    transit_speed_m_s: float = Field(default=0.25, gt=0, le=1.0)
    accel_m_s2: float = Field(default=1.0, gt=0, le=5.0)
    motion_timeout_s: float = Field(default=60.0, gt=0, description="longest one motion may take")
    protective_stop_unlock_delay_s: float = Field(
        default=5.0, ge=0, description="UR: a protective stop can be released 5 s after it happened"
    )
    reconnect_period_s: float = Field(default=1.0, gt=0)


CONFIG_MODEL = RobotConfig
