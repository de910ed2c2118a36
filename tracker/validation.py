"""Input checks shared by trackers: clear ``ValueError`` on bad frames and boxes."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["check_box", "check_frame"]


def check_frame(frame_bgr: object) -> np.ndarray:
    """Return ``frame_bgr`` if it is an HxWx3 uint8 array, else raise ``ValueError``."""
    if not isinstance(frame_bgr, np.ndarray):
        raise ValueError(f"frame must be a numpy array, got {type(frame_bgr).__name__}")
    if frame_bgr.ndim != 3 or frame_bgr.shape[2] != 3:
        raise ValueError(f"frame must be HxWx3 (BGR), got shape {frame_bgr.shape}")
    if frame_bgr.dtype != np.uint8:
        raise ValueError(f"frame must be uint8, got {frame_bgr.dtype}")
    if frame_bgr.shape[0] < 1 or frame_bgr.shape[1] < 1:
        raise ValueError(f"frame is empty: shape {frame_bgr.shape}")
    return frame_bgr


def check_box(
    box_xywh: Sequence[float], frame_wh: tuple[int, int]
) -> tuple[float, float, float, float]:
    """Validate an x, y, w, h box in pixels against a frame size; return it as floats.

    The box may lie partly outside the frame, but it needs a finite, positive size and
    must overlap the frame.
    """
    try:
        values = tuple(float(v) for v in box_xywh)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"box must be four numbers x, y, w, h; got {box_xywh!r}") from exc
    if len(values) != 4:
        raise ValueError(f"box must be four numbers x, y, w, h; got {box_xywh!r}")
    x, y, w, h = values
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"box must be finite, got {values}")
    if w <= 0 or h <= 0:
        raise ValueError(f"box must have positive width and height, got w={w}, h={h}")
    width, height = frame_wh
    if x >= width or y >= height or x + w <= 0 or y + h <= 0:
        raise ValueError(f"box {values} does not overlap the {width}x{height} frame")
    return x, y, w, h
