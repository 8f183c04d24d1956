"""The camera's pixel noise: every channel noised with the configured std, saturating at 0 and 255, a fresh
window of the noise bank per frame."""

import itertools

import numpy as np
import pytest

from services.sim.config import ErrorConfig
from services.sim.lens_model import SensorErrors


def test_every_channel_gets_noise_of_the_configured_std() -> None:
    image = np.full((200, 200, 3), 128, np.uint8)
    sensor = SensorErrors(image.shape, ErrorConfig(pixel_noise_std_levels=4.0, blur_sigma_px=0.0), seed=3)
    noisy = sensor.apply(image).astype(float)
    stds = noisy.std(axis=(0, 1))
    assert np.all(np.abs(stds - 4.0) < 0.2), stds
    assert abs(noisy.mean() - 128) < 0.2


def test_consecutive_frames_get_independent_noise() -> None:
    image = np.full((120, 160, 3), 128, np.uint8)
    sensor = SensorErrors(image.shape, ErrorConfig(pixel_noise_std_levels=4.0, blur_sigma_px=0.0), seed=5)
    frames = [sensor.apply(image).astype(float) - 128 for _ in range(20)]
    for a, b in itertools.pairwise(frames):
        r = np.corrcoef(a.ravel(), b.ravel())[0, 1]
        assert abs(r) < 0.05, r
    # a pixel's values over frames scatter with the configured std (not one fixed pattern)
    assert np.stack(frames)[:, 60, 80, 0].std() > 2.0


def test_noise_saturates_instead_of_wrapping() -> None:
    black, white = np.zeros((50, 50, 3), np.uint8), np.full((50, 50, 3), 255, np.uint8)
    errors = ErrorConfig(pixel_noise_std_levels=8.0, blur_sigma_px=0.0)
    sensor = SensorErrors(black.shape, errors, seed=4)
    assert sensor.apply(black).max() < 64  # a wrapped -1 would read 255
    assert sensor.apply(white).min() > 191


def test_no_noise_leaves_the_image() -> None:
    image = np.arange(300, dtype=np.uint8).reshape(10, 10, 3)
    sensor = SensorErrors(image.shape, ErrorConfig(pixel_noise_std_levels=0.0, blur_sigma_px=0.0), seed=0)
    assert np.array_equal(sensor.apply(image), image)


def test_a_frame_of_another_size_is_refused() -> None:
    sensor = SensorErrors((10, 10, 3), ErrorConfig(), seed=0)
    with pytest.raises(ValueError, match=r"shape \(12, 10, 3\)"):
        sensor.apply(np.zeros((12, 10, 3), np.uint8))
