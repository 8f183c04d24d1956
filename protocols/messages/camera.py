"""Camera frames: a typed header that travels beside the raw image bytes (never base64 in JSON)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from protocols.messages.base import Message

ImageEncoding = Literal["rgb8", "bgr8", "mono8", "png", "jpeg"]

#: bytes per pixel of the raw encodings
RAW_BYTES_PER_PIXEL: dict[str, int] = {"rgb8": 3, "bgr8": 3, "mono8": 1}


class CameraIntrinsics(BaseModel):
    """Pinhole intrinsics and OpenCV distortion (k1, k2, p1, p2, k3) of a camera."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    fx_px: float = Field(gt=0)
    fy_px: float = Field(gt=0)
    cx_px: float
    cy_px: float
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)


class CameraFrameHeader(Message):
    """Describes the image bytes that follow it in the same bus payload."""

    camera: str = Field(min_length=1)
    seq: int = Field(ge=0)
    width_px: int = Field(gt=0)
    height_px: int = Field(gt=0)
    encoding: ImageEncoding
    intrinsics: CameraIntrinsics
    frame_id: str = "camera_optical"

    def expected_raw_size_bytes(self) -> int | None:
        """Size the pixel data must have for raw encodings; None for compressed ones."""
        bpp = RAW_BYTES_PER_PIXEL.get(self.encoding)
        return None if bpp is None else self.width_px * self.height_px * bpp
