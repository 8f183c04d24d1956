"""Where frames come from: the lab bus (the sim, or any camera node) or a real camera through OpenCV. Both hand
out decoded RGB images with the camera's reported intrinsics; `trigger()` asks for a fresh frame when the
source can be triggered."""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from protocols import topics
from protocols.bus import Bus, BusError
from protocols.frame_pixels import frame_pixels
from protocols.messages import CameraFrameHeader, CameraIntrinsics, FrameRequest


@dataclass(frozen=True)
class Frame:
    stamp_ns: int
    seq: int
    rgb: np.ndarray
    intrinsics: CameraIntrinsics


class FrameSource(Protocol):
    def next_frame(self, timeout_s: float) -> Frame | None: ...

    def trigger(self) -> None: ...

    def close(self) -> None: ...


class BusFrameSource:
    """Frames from `sim/camera_frame`; a trigger asks the sim to render one now."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self._latest: queue.Queue[tuple[CameraFrameHeader, bytes]] = queue.Queue(maxsize=1)
        self._sub = bus.subscribe_frames(topics.CAMERA_FRAME, self._on_frame)
        self._trigger_lock = threading.Lock()

    def _on_frame(self, header: CameraFrameHeader, data: bytes, key: str) -> None:
        with contextlib.suppress(queue.Empty):
            self._latest.get_nowait()  # keep only the newest frame
        self._latest.put_nowait((header, data))

    def next_frame(self, timeout_s: float) -> Frame | None:
        try:
            header, data = self._latest.get(timeout=timeout_s)
        except queue.Empty:
            return None
        return Frame(header.stamp_ns, header.seq, frame_pixels(header, data), header.intrinsics)

    def trigger(self) -> None:
        """Ask for a frame unless one asked for is still on its way (triggers never pile up)."""
        if not self._trigger_lock.acquire(blocking=False):
            return

        def ask() -> None:
            try:
                with contextlib.suppress(BusError):  # untriggerable: frames still stream
                    self.bus.query(topics.RENDER_FRAME, FrameRequest(purpose="localize"), timeout_s=5.0)
            finally:
                self._trigger_lock.release()

        threading.Thread(target=ask, daemon=True).start()

    def close(self) -> None:
        self._sub.close()


class OpenCvFrameSource:
    """A real camera through cv2.VideoCapture; intrinsics come from the calibration file."""

    def __init__(self, device: str, intrinsics: CameraIntrinsics) -> None:
        self._cap = cv2.VideoCapture(int(device) if device.isdigit() else device)
        if not self._cap.isOpened():
            raise RuntimeError(f"cannot open camera {device!r}")
        self.intrinsics = intrinsics
        self._seq = 0

    def next_frame(self, timeout_s: float) -> Frame | None:
        ok, bgr = self._cap.read()
        if not ok:
            return None
        self._seq += 1
        return Frame(time.time_ns(), self._seq, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), self.intrinsics)

    def trigger(self) -> None:
        pass  # free-running

    def close(self) -> None:
        self._cap.release()
