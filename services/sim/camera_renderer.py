"""Renders camera frames on a thread of its own, off the physics hot path. One mujoco.Renderer per process
(a second one after closing the first corrupted the heap under EGL), created and used on that thread."""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable

import cv2
import mujoco
import numpy as np

from protocols.messages import CameraFrameHeader
from protocols.messages.camera import CameraIntrinsics, ImageEncoding
from services.sim.config import CameraSensorConfig, SimConfig
from services.sim.lens_model import LensModel, SensorErrors

log = logging.getLogger("pushlab.sim.camera")
RENDER_MARGIN_RATIO = 1.1  # the ideal image covers 10 % more than the lens sees: no black corners
RENDER_THREADS_COUNT = 1  # rasteriser and image-maths threads of the renderer (see `_loop`)


def nominal_intrinsics(cam: CameraSensorConfig) -> CameraIntrinsics:
    """What the camera reports about itself (datasheet focal length, principal point at the image centre, no
    distortion), as a real camera's factory intrinsics do; the true lens is in the config. Calibration finds it."""
    return CameraIntrinsics(fx_px=cam.fx_px, fy_px=cam.fy_px, cx_px=cam.width_px / 2, cy_px=cam.height_px / 2)


class CameraRenderer:
    """Queue a snapshot of the physics state; the thread renders it and hands (header, bytes) to `publish`."""

    def __init__(
        self,
        cfg: SimConfig,
        model: mujoco.MjModel,
        publish: Callable[[CameraFrameHeader, bytes], None],
        encoding: ImageEncoding | None = None,
    ) -> None:
        self.cfg = cfg
        self.model = model
        self.publish = publish
        self.encoding = encoding or cfg.camera.encoding
        self._queue: queue.Queue[
            tuple[tuple[np.ndarray, np.ndarray, np.ndarray], int, threading.Event | None] | None
        ] = queue.Queue(maxsize=4)
        self._seq = 0
        self._last: tuple[int, int] = (-1, 0)
        self._thread = threading.Thread(target=self._run, name="camera", daemon=True)
        self.render_ms: list[float] = []
        self.error: BaseException | None = None
        self._sensor_seed: int | None = None  # a new seed for the sensor noise of the frames requested after it
        self._set_up = threading.Event()  # the GL context, the lens maps and the sensor model exist (or it failed)

    def start(self) -> None:
        self._thread.start()

    def wait_set_up(self, timeout_s: float) -> None:
        """Until the thread has its GL context and lens maps: the sim serves RTDE only after that start-up's load,
        which a client's stream (a gap over 2.5 s ends ur_rtde's receive thread) should not meet. RuntimeError
        naming the cause if it failed or did not finish in `timeout_s`."""
        if not self._set_up.wait(timeout_s):
            raise RuntimeError(f"the camera renderer did not start within {timeout_s:g} s")
        if self.error is not None:
            raise RuntimeError(f"the camera renderer failed to start: {self.error}") from self.error

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=10)

    def request(self, data: mujoco.MjData, stamp_ns: int, done: threading.Event | None = None) -> bool:
        """Queue a frame of this physics state (copied now); False if the renderer is behind (frame skipped)."""
        state = (data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy())
        try:
            self._queue.put_nowait((state, stamp_ns, done))
            return True
        except queue.Full:
            return False

    def reseed_sensor(self, seed: int) -> None:
        """The sensor noise of every frame requested from now on drawn from `seed` (a benchmark run's own)."""
        self._sensor_seed = seed

    @property
    def last_frame(self) -> tuple[int, int]:
        """(seq, stamp_ns) of the last frame published."""
        return self._last

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # keep the failure visible to the node instead of dying silently
            self.error = exc
            log.exception("camera renderer failed")
        finally:
            self._set_up.set()

    def _loop(self) -> None:
        cam = self.cfg.camera
        width, height = round(cam.width_px * RENDER_MARGIN_RATIO), round(cam.height_px * RENDER_MARGIN_RATIO)
        # one thread each for Mesa's software rasteriser and OpenCV: measured for a 704 x 528 frame, llvmpipe's two
        # threads cost 7.8 ms of CPU for a 6.1 ms render, one thread 6.0 ms for 6.0 ms; OpenCV's remap and blur
        # likewise. A frame's latency is unchanged and the CPU goes to the processes waiting on it (a farm).
        # An LP_NUM_THREADS set by the user wins.
        os.environ.setdefault("LP_NUM_THREADS", str(RENDER_THREADS_COUNT))
        cv2.setNumThreads(RENDER_THREADS_COUNT)
        renderer = mujoco.Renderer(self.model, height, width)
        data = mujoco.MjData(self.model)
        lens = LensModel.build(cam, (width, height), cam.fy_px, self.cfg.errors.lens_distortion_enabled)
        sensor = SensorErrors((cam.height_px, cam.width_px, 3), self.cfg.errors, self.cfg.errors.seed + 1)
        intrinsics = nominal_intrinsics(cam)
        self._set_up.set()
        while True:
            item = self._queue.get()
            if item is None:
                break
            (qpos, mocap_pos, mocap_quat), stamp_ns, done = item
            if self._sensor_seed is not None:
                sensor.reseed(self._sensor_seed)
                self._sensor_seed = None
            t0 = time.perf_counter()
            data.qpos[:] = qpos
            data.mocap_pos[:] = mocap_pos
            data.mocap_quat[:] = mocap_quat
            mujoco.mj_kinematics(self.model, data)
            mujoco.mj_camlight(self.model, data)
            renderer.update_scene(data, camera="camera")
            ideal = renderer.render()
            image = sensor.apply(lens.apply(ideal))
            payload, encoding = self._encode(image)
            header = CameraFrameHeader(
                stamp_ns=stamp_ns,
                camera="camera",
                seq=self._seq,
                width_px=cam.width_px,
                height_px=cam.height_px,
                encoding=encoding,
                intrinsics=intrinsics,
            )
            self.render_ms.append((time.perf_counter() - t0) * 1000)
            self.publish(header, payload)
            self._last = (self._seq, stamp_ns)
            self._seq += 1
            if done is not None:
                done.set()
        renderer.close()

    def _encode(self, image: np.ndarray) -> tuple[bytes, ImageEncoding]:
        if self.encoding in ("png", "jpeg"):
            bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        if self.encoding == "png":
            ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            if ok:
                return buf.tobytes(), "png"
        if self.encoding == "jpeg":
            ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.cfg.camera.jpeg_quality_percent])
            if ok:
                return buf.tobytes(), "jpeg"
        return np.ascontiguousarray(image).tobytes(), "rgb8"
