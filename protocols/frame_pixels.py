"""A camera frame's pixels from its header and data, for every service and tool that looks at them (the camera,
the explorer's stored images, the sim's rendered cell, the benches)."""

from __future__ import annotations

import cv2
import numpy as np

from protocols.messages import CameraFrameHeader


def frame_pixels(header: CameraFrameHeader, data: bytes) -> np.ndarray:
    """A frame's pixels as RGB (the header says how `data` is encoded: png, jpeg, rgb8, bgr8 or mono8); data that
    does not decode is a ValueError naming the frame. `codec.decode_frame` splits the bus payload first."""
    if header.encoding in ("png", "jpeg"):
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"frame {header.seq}: {header.encoding} data does not decode")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1}[header.encoding]
    img = np.frombuffer(data, np.uint8).reshape(header.height_px, header.width_px, channels)
    if header.encoding == "bgr8":
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB) if channels == 1 else img
