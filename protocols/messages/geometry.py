"""Plain geometric values used inside messages (not messages themselves)."""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field


class SE2Pose(BaseModel):
    """A planar pose: position on the table plane and yaw about the table normal."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    x_m: float
    y_m: float
    yaw_rad: float = Field(ge=-math.pi - 1e-9, le=math.pi + 1e-9, description="wrapped to [-pi, pi]")


class Pose3D(BaseModel):
    """A 3-D pose as UR controllers report it: position and rotation vector (axis * angle)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    x_m: float
    y_m: float
    z_m: float
    rx_rad: float
    ry_rad: float
    rz_rad: float
