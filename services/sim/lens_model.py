"""From the ideal pinhole image the renderer draws to what the real camera delivers: the camera's own
intrinsics and lens distortion (one remap), then blur and pixel noise. Pure image maths (numpy, OpenCV)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.sim.config import CameraSensorConfig, ErrorConfig


@dataclass
class LensModel:
    map_x: np.ndarray
    map_y: np.ndarray

    @classmethod
    def build(
        cls, cam: CameraSensorConfig, render_size_px: tuple[int, int], render_f_px: float, distortion_enabled: bool
    ) -> LensModel:
        """For each output pixel: undistort with the real K and distortion, project with the render's K."""
        w, h = cam.width_px, cam.height_px
        k_real = np.array([[cam.fx_px, 0, cam.cx_px], [0, cam.fy_px, cam.cy_px], [0, 0, 1.0]])
        dist = np.array(cam.distortion if distortion_enabled else (0.0,) * 5, dtype=float)
        us, vs = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pts = np.stack([us.ravel(), vs.ravel()], axis=1).reshape(-1, 1, 2)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
        normalized = cv2.undistortPoints(pts, k_real, dist, None, None, None, criteria).reshape(-1, 2)
        rw, rh = render_size_px
        map_x = (normalized[:, 0] * render_f_px + (rw - 1) / 2).reshape(h, w).astype(np.float32)
        map_y = (normalized[:, 1] * render_f_px + (rh - 1) / 2).reshape(h, w).astype(np.float32)
        return cls(map_x, map_y)

    def apply(self, ideal: np.ndarray) -> np.ndarray:
        return cv2.remap(ideal, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


#: noise fields drawn at start; each frame adds one of them at a random offset (see `SensorErrors`)
NOISE_BANK_COUNT = 8
NOISE_BANK_MARGIN_PX = 48


class SensorErrors:
    """Optical blur and Gaussian sensor noise of a real camera, per frame.

    Drawing a fresh noise image per frame cost 4.6 ms of a frame's 13 ms (OpenCV's generator; numpy's is 4x
    slower). Instead `NOISE_BANK_COUNT` fields a little larger than the frame are drawn once, and each frame adds
    a window of a randomly chosen one at a random offset: every pixel's noise is still Gaussian with the
    configured std and independent of its neighbours, and two frames repeat a pixel's value only when the same
    field and offset come up (1 in 8 x 49^2 = 19,208). Adding a window costs 0.3 ms."""

    def __init__(self, shape: tuple[int, ...], errors: ErrorConfig, seed: int) -> None:
        self.errors = errors
        self._rng = np.random.default_rng(seed)
        self._bank: list[np.ndarray] = []
        if errors.pixel_noise_std_levels > 0:
            h, w = shape[0], shape[1]
            channels = shape[2] if len(shape) == 3 else 1
            cv2.setRNGSeed(seed)
            for _ in range(NOISE_BANK_COUNT):
                field = np.empty((h + NOISE_BANK_MARGIN_PX, w + NOISE_BANK_MARGIN_PX, *shape[2:]), np.int16)
                # mean and std per channel: scalars would noise the first channel only
                cv2.randn(field, np.zeros(channels), np.full(channels, errors.pixel_noise_std_levels))
                self._bank.append(field)
        self.shape = shape

    def reseed(self, seed: int) -> None:
        """Which noise field and offset each later frame gets, from a new generator (the fields stay)."""
        self._rng = np.random.default_rng(seed)

    def apply(self, image: np.ndarray) -> np.ndarray:
        if image.shape != self.shape:
            raise ValueError(f"frame of shape {image.shape}, the sensor model was built for {self.shape}")
        out = image
        if self.errors.blur_sigma_px > 0:
            out = cv2.GaussianBlur(out, (0, 0), self.errors.blur_sigma_px)
        if self._bank:
            k, dy, dx = (
                int(v)
                for v in self._rng.integers(0, (len(self._bank), NOISE_BANK_MARGIN_PX + 1, NOISE_BANK_MARGIN_PX + 1))
            )
            noise = self._bank[k][dy : dy + self.shape[0], dx : dx + self.shape[1]]
            out = cv2.add(out, noise, dtype=cv2.CV_8U)  # saturates at 0 and 255
        return out
