"""The crop routine: known patches at known places, mean padding at the borders."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.tracker.official_reference import subwindow
from tracker.crop import get_subwindow

MEAN = np.array([10.7, 200.2, 55.9])


def _hwc(crop: np.ndarray) -> np.ndarray:
    assert crop.dtype == np.float32 and crop.shape[:2] == (1, 3)
    return crop[0].transpose(1, 2, 0)


def test_inside_crop_is_the_pasted_patch() -> None:
    rng = np.random.default_rng(1)
    frame = rng.integers(0, 256, (100, 120, 3), dtype=np.uint8)
    patch = rng.integers(0, 256, (21, 21, 3), dtype=np.uint8)
    frame[29:50, 39:60] = patch
    # side 21 around (50, 40): left edge floor(50 - 11 + 0.5) = 39, top floor(29.5) = 29.
    crop = get_subwindow(frame, (50.0, 40.0), 21, 21, MEAN)
    np.testing.assert_array_equal(_hwc(crop), patch)


def test_border_crop_is_padded_with_the_mean() -> None:
    rng = np.random.default_rng(2)
    frame = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    # side 15 around (2, 3): left edge floor(2 - 8 + 0.5) = -6, top floor(3 - 8 + 0.5) = -5.
    crop = _hwc(get_subwindow(frame, (2.0, 3.0), 15, 15, MEAN))
    fill = np.array([10, 200, 55], dtype=np.float32)  # stored in the uint8 image
    np.testing.assert_array_equal(crop[5:, 6:], frame[0:10, 0:9])
    assert (crop[:5] == fill).all()
    assert (crop[:, :6] == fill).all()


def test_bottom_right_padding_and_fully_outside() -> None:
    frame = np.full((30, 40, 3), 77, dtype=np.uint8)
    crop = _hwc(get_subwindow(frame, (39.0, 29.0), 10, 10, MEAN))
    # left edge floor(39 - 5.5 + 0.5) = 34: columns 34..39 inside, 40..43 padded.
    assert (crop[:6, :6] == 77).all()
    assert (crop[:, 6:] == [10, 200, 55]).all()
    assert (crop[6:, :] == [10, 200, 55]).all()
    outside = _hwc(get_subwindow(frame, (500.0, -300.0), 8, 8, MEAN))
    assert (outside == [10, 200, 55]).all()


def test_resize_is_bilinear_to_model_size() -> None:
    rng = np.random.default_rng(3)
    frame = rng.integers(0, 256, (90, 90, 3), dtype=np.uint8)
    crop = _hwc(get_subwindow(frame, (45.0, 45.0), 20, 40, MEAN))
    window = frame[25:65, 25:65]  # floor(45 - 20.5 + 0.5) = 25
    np.testing.assert_array_equal(crop, cv2.resize(window, (20, 20)).astype(np.float32))


@pytest.mark.parametrize("seed", range(6))
def test_matches_the_official_full_image_padding(seed: int) -> None:
    rng = np.random.default_rng(seed)
    frame = rng.integers(0, 256, (rng.integers(20, 90), rng.integers(20, 90), 3), dtype=np.uint8)
    mean = frame.reshape(-1, 3).mean(axis=0)
    for _ in range(20):
        centre = rng.uniform(-30, 120, size=2)
        side = int(rng.integers(1, 150))
        model = int(rng.choice([side, 127, 31]))
        ours = get_subwindow(frame, centre, model, side, mean)
        theirs = subwindow(frame, centre, model, side, mean).numpy()
        np.testing.assert_array_equal(ours, theirs)
