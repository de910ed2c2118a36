"""SiamFC-style context crops done as one affine warp from the full frame.

The official pipeline first cuts a 511 x 511 patch around the target (context 0.5,
target scaled so that its context square is 127 px), then cuts the augmented 127
template and 287 search crops from that patch. Composing both steps into one warp
gives the same geometry without storing the 511 patches; padding uses the frame's
mean colour, as the inference crop does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["CropWindow", "context_side_px", "crop_window", "transform_box"]


def context_side_px(w_px: float, h_px: float, context_amount: float = 0.5) -> float:
    """Side of the square context window of a ``w x h`` target: ``sqrt((w+p)(h+p))``."""
    pad = context_amount * (w_px + h_px)
    return math.sqrt(max((w_px + pad) * (h_px + pad), 1e-6))


@dataclass(frozen=True)
class CropWindow:
    """A window of the frame, ``(cx, cy)`` centre and ``(w, h)`` size in frame pixels."""

    cx_px: float
    cy_px: float
    w_px: float
    h_px: float

    def matrix(self, out_size_px: int) -> np.ndarray:
        """The 2x3 affine that maps the window's corners onto ``0..out_size-1``."""
        x1 = self.cx_px - self.w_px / 2
        y1 = self.cy_px - self.h_px / 2
        a = (out_size_px - 1) / self.w_px
        b = (out_size_px - 1) / self.h_px
        return np.array([[a, 0.0, -a * x1], [0.0, b, -b * y1]], dtype=np.float64)


def crop_window(
    image_bgr: np.ndarray,
    window: CropWindow,
    out_size_px: int,
    border_bgr: tuple[float, float, float],
) -> np.ndarray:
    """The window resampled to ``out_size x out_size`` (bilinear), padded with ``border``."""
    return cv2.warpAffine(
        image_bgr,
        window.matrix(out_size_px),
        (out_size_px, out_size_px),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=border_bgr,
    )


def transform_box(box_xyxy_px: np.ndarray, window: CropWindow, out_size_px: int) -> np.ndarray:
    """Corners of a frame box in the coordinates of the crop of ``window``."""
    m = window.matrix(out_size_px)
    x1, y1, x2, y2 = (float(v) for v in box_xyxy_px)
    return np.array(
        [
            m[0, 0] * x1 + m[0, 2],
            m[1, 1] * y1 + m[1, 2],
            m[0, 0] * x2 + m[0, 2],
            m[1, 1] * y2 + m[1, 2],
        ],
        dtype=np.float32,
    )
