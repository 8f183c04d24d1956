"""A frame's pixels come out as the RGB image that went in, whatever the camera's encoding; data that does not
decode is an error naming the frame (one decoder for the camera, the explorer, the sim's rendered cell and the
benches: protocols/frame_pixels.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from protocols.frame_pixels import frame_pixels
from protocols.messages import CameraFrameHeader, CameraIntrinsics

RGB = np.random.default_rng(7).integers(0, 256, (6, 8, 3), dtype=np.uint8)


def _header(encoding: str, seq: int = 11) -> CameraFrameHeader:
    return CameraFrameHeader(
        camera="front", seq=seq, width_px=8, height_px=6, encoding=encoding,
        intrinsics=CameraIntrinsics(fx_px=500, fy_px=500, cx_px=4, cy_px=3),
    )  # fmt: skip


def _data(encoding: str) -> bytes:
    bgr = cv2.cvtColor(RGB, cv2.COLOR_RGB2BGR)
    if encoding == "rgb8":
        return RGB.tobytes()
    if encoding == "bgr8":
        return bgr.tobytes()
    if encoding == "png":
        return cv2.imencode(".png", bgr)[1].tobytes()
    raise AssertionError(encoding)


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "png"])
def test_lossless_encodings_give_back_the_rgb_image(encoding):
    out = frame_pixels(_header(encoding), _data(encoding))
    assert out.shape == RGB.shape and out.dtype == np.uint8
    assert np.array_equal(out, RGB)


def test_jpeg_decodes_to_rgb_close_to_the_original():
    flat = np.zeros_like(RGB)
    flat[:, :] = (200, 40, 90)  # one colour: jpeg keeps it to a few levels, and a channel swap would be far off
    data = cv2.imencode(".jpg", cv2.cvtColor(flat, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 100])[1].tobytes()
    out = frame_pixels(_header("jpeg"), data)
    assert out.shape == RGB.shape
    assert np.abs(out.astype(int) - flat.astype(int)).max() <= 3


def test_mono8_becomes_three_equal_channels():
    gray = RGB[:, :, 0].copy()
    out = frame_pixels(_header("mono8"), gray.tobytes())
    assert out.shape == (6, 8, 3) and all(np.array_equal(out[:, :, c], gray) for c in range(3))


@pytest.mark.parametrize("encoding", ["png", "jpeg"])
def test_compressed_data_that_does_not_decode_names_the_frame(encoding):
    with pytest.raises(ValueError, match=f"frame 11: {encoding} data does not decode"):
        frame_pixels(_header(encoding), b"not an image at all")
