"""Preview images for the operator: a small JPEG of the frame with the tracked box drawn."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["encode_preview"]

BOX_COLOUR_BGR = (0, 255, 0)


def encode_preview(
    image_bgr: np.ndarray,
    box_xywh_px: tuple[float, float, float, float] | None = None,
    *,
    width_px: int = 320,
    jpeg_quality: int = 60,
) -> bytes:
    """Scale ``image_bgr`` to ``width_px`` wide (never up), draw the box, encode as JPEG.

    ``box_xywh_px`` is in the full frame's pixels; the preview message carries the full
    frame's size so that an operator's selection maps back to it.
    """
    height, width = image_bgr.shape[:2]
    scale = min(1.0, width_px / float(width))
    small = image_bgr
    if scale < 1.0:
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        small = cv2.resize(image_bgr, size, interpolation=cv2.INTER_AREA)
    else:
        small = image_bgr.copy()
    if box_xywh_px is not None and all(np.isfinite(box_xywh_px)):
        x, y, w, h = (v * scale for v in box_xywh_px)
        cv2.rectangle(small, (round(x), round(y)), (round(x + w), round(y + h)), BOX_COLOUR_BGR, 2)
    ok, encoded = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return encoded.tobytes()
