"""The `[services.camera]` block: where frames come from, which detector, the tag layout, the filter."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from services.service_config import ServiceConfig


class TagLayout(BaseModel):
    """Where the tags are (measured on the cell): the box tag in the box frame, the bundle in the table frame.
    Defaults are the simulated cell's nominal layout (services/sim/world_xml.py)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    box_tag_id: int = 0
    box_tag_size_m: float = Field(default=0.08, gt=0, description="black square edge")
    box_tag_height_m: float = Field(default=0.1128, gt=0, description="tag surface above the table (box top)")
    bundle_tag_ids: tuple[int, int, int, int] = (1, 2, 3, 4)
    bundle_tag_size_m: float = Field(default=0.09, gt=0)
    bundle_tag_centres_m: tuple[tuple[float, float, float], ...] = (
        (-0.14875, 0.33125, 0.0048),
        (0.14875, 0.33125, 0.0048),
        (0.14875, 0.62875, 0.0048),
        (-0.14875, 0.62875, 0.0048),
    )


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
    nominal_camera_position_m: tuple[float, float, float] = (0.0, -0.95, 0.8)
    nominal_camera_look_at_m: tuple[float, float, float] = (0.0, 0.12, 0.0)
    extrinsics_filter_weight_ratio: float = Field(
        default=0.95, ge=0, lt=1, description="low-pass weight of the old extrinsics (the camera is static)"
    )
    bundle_min_tags_count: int = Field(
        default=3, ge=2, description="update the extrinsics only from views with this many bundle tags"
    )
    pupil_quad_decimate_ratio: float = Field(
        default=2.0, ge=1, description="pupil-apriltags decimation: 2 ~80 Hz, 1 ~20 Hz (bench localize)"
    )
    pose_filter_weight_ratio: float = Field(default=0.5, ge=0, lt=1, description="low-pass weight of the old pose")
    settle_count: int = Field(default=3, ge=1, description="consecutive estimates that must agree")
    settle_position_tolerance_m: float = Field(default=0.001, gt=0)
    settle_yaw_tolerance_rad: float = Field(default=0.005, gt=0)
    tags: TagLayout = TagLayout()


CONFIG_MODEL = CameraServiceConfig
