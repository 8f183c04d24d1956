"""The camera's pixel noise: every channel noised with the configured std, saturating at 0 and 255."""

import cv2
import numpy as np

from services.sim.config import ErrorConfig
from services.sim.lens_model import sensor_errors


def test_every_channel_gets_noise_of_the_configured_std() -> None:
    cv2.setRNGSeed(3)
    image = np.full((200, 200, 3), 128, np.uint8)
    noisy = sensor_errors(image, ErrorConfig(pixel_noise_std_levels=4.0, blur_sigma_px=0.0)).astype(float)
    stds = noisy.std(axis=(0, 1))
    assert np.all(np.abs(stds - 4.0) < 0.2), stds
    assert abs(noisy.mean() - 128) < 0.2


def test_noise_saturates_instead_of_wrapping() -> None:
    cv2.setRNGSeed(4)
    black, white = np.zeros((50, 50, 3), np.uint8), np.full((50, 50, 3), 255, np.uint8)
    errors = ErrorConfig(pixel_noise_std_levels=8.0, blur_sigma_px=0.0)
    assert sensor_errors(black, errors).max() < 64  # a wrapped -1 would read 255
    assert sensor_errors(white, errors).min() > 191


def test_no_noise_leaves_the_image() -> None:
    image = np.arange(300, dtype=np.uint8).reshape(10, 10, 3)
    out = sensor_errors(image, ErrorConfig(pixel_noise_std_levels=0.0, blur_sigma_px=0.0))
    assert np.array_equal(out, image)
