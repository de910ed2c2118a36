"""Square crops around the target with mean padding (the official ``get_subwindow``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

__all__ = ["crop_patch_hwc", "crop_window", "get_subwindow"]


def crop_window(centre: float, side: int) -> tuple[int, int]:
    """First and last pixel index (inclusive) of a crop of ``side`` px around ``centre``."""
    start = math.floor(centre - (side + 1) / 2.0 + 0.5)
    return start, start + side - 1


def crop_patch_hwc(
    image_bgr: np.ndarray,
    centre_xy: Sequence[float],
    model_size: int,
    crop_size: int,
    pad_bgr: np.ndarray | Sequence[float],
) -> np.ndarray:
    """Crop a ``crop_size`` square at ``centre_xy``, resized to ``model_size``; HxWx3 uint8.

    Pixels outside the image take the channel mean ``pad_bgr``, stored in the uint8 image
    as the official code does (the fraction is dropped). The crop is resized with bilinear
    ``cv2.resize`` only when ``crop_size != model_size``. Channels stay BGR. The result
    may be a view of ``image_bgr``.
    """
    side = int(crop_size)
    if side < 1:
        raise ValueError(f"crop size must be >= 1 px, got {crop_size}")
    height, width = image_bgr.shape[:2]
    x0, x1 = crop_window(float(centre_xy[0]), side)
    y0, y1 = crop_window(float(centre_xy[1]), side)
    inside = x0 >= 0 and y0 >= 0 and x1 < width and y1 < height
    if inside:
        patch = image_bgr[y0 : y1 + 1, x0 : x1 + 1]
    else:
        fill = np.asarray(pad_bgr, dtype=np.float64).astype(np.uint8)
        patch = np.empty((side, side, 3), dtype=np.uint8)
        patch[:] = fill
        sx0, sy0 = max(x0, 0), max(y0, 0)
        sx1, sy1 = min(x1, width - 1), min(y1, height - 1)
        if sx0 <= sx1 and sy0 <= sy1:
            patch[sy0 - y0 : sy1 - y0 + 1, sx0 - x0 : sx1 - x0 + 1] = image_bgr[
                sy0 : sy1 + 1, sx0 : sx1 + 1
            ]
    if side != model_size:
        patch = cv2.resize(patch, (model_size, model_size))
    return np.asarray(patch)


def get_subwindow(
    image_bgr: np.ndarray,
    centre_xy: Sequence[float],
    model_size: int,
    crop_size: int,
    pad_bgr: np.ndarray | Sequence[float],
) -> np.ndarray:
    """:func:`crop_patch_hwc` as the official code returns it: 1x3xHxW float32, 0..255."""
    patch = crop_patch_hwc(image_bgr, centre_xy, model_size, crop_size, pad_bgr)
    return np.ascontiguousarray(patch.transpose(2, 0, 1)[np.newaxis], dtype=np.float32)
