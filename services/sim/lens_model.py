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


def sensor_errors(image: np.ndarray, errors: ErrorConfig) -> np.ndarray:
    """Optical blur and sensor noise of a real camera. The noise comes from OpenCV's generator of the calling
    thread (seed it with cv2.setRNGSeed): 4x faster than numpy's, which cost 19 of a frame's 39 ms."""
    out = image
    if errors.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), errors.blur_sigma_px)
    if errors.pixel_noise_std_levels > 0:
        noise = np.empty(out.shape, np.int16)
        channels = out.shape[2] if out.ndim == 3 else 1
        # mean and std per channel: scalars would noise the first channel only
        cv2.randn(noise, np.zeros(channels), np.full(channels, errors.pixel_noise_std_levels))
        out = cv2.add(out, noise, dtype=cv2.CV_8U)  # saturates at 0 and 255
    return out
