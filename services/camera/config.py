"""The `[services.camera]` block: where frames come from, which detector, the filter. The tag layout and the
camera's nominal mounting come from the lab_config's `[cell]` block."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from lab_config.service_block import ServiceConfig


class CameraServiceConfig(ServiceConfig):
    frame_source: Literal["bus", "opencv"] = Field(default="bus", description="sim frames, or a real camera")
    opencv_device: str = Field(default="0", description="VideoCapture index or URL when frame_source = opencv")
    detector: Literal["pupil", "opencv", "opencv_refined"] = Field(
        default="pupil", description="by measurement (pushlab bench localize): fastest and finds the small tags"
    )
    calibration_file: str | None = Field(
        default=None, description="intrinsics from `pushlab calibrate`; None: the frame header's intrinsics"
    )
    use_bundle: bool = Field(default=True, description="camera extrinsics from the mount-plate bundle (4.2)")
    extrinsics_filter_weight_ratio: float = Field(
        default=0.95, ge=0, lt=1, description="low-pass weight of the old extrinsics (the camera is static)"
    )
    bundle_min_tags_count: int = Field(
        default=3, ge=2, le=4, description="update the extrinsics only from views with this many bundle tags"
    )
    pupil_quad_decimate_ratio: float = Field(
        default=2.0, ge=1, le=8, description="pupil-apriltags decimation: 2 ~80 Hz, 1 ~20 Hz (bench localize)"
    )
    live_rate_hz: float = Field(
        default=5.0,
        gt=0,
        le=1000,
        description="between localisations, estimate at most this many frames per second (the live pose stream); "
        "while localising, every frame",
    )
    pose_filter_weight_ratio: float = Field(default=0.5, ge=0, lt=1, description="low-pass weight of the old pose")
    settle_count: int = Field(default=3, ge=1, le=100, description="consecutive estimates that must agree")
    settle_position_tolerance_m: float = Field(default=0.001, gt=0, le=0.1)
    settle_yaw_tolerance_rad: float = Field(default=0.005, gt=0, le=0.5)


CONFIG_MODEL = CameraServiceConfig
