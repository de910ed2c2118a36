"""Sensor effects: motion blur, exposure gain with vignetting, read noise, JPEG.

Noise comes from a bank drawn once per camera; each frame picks its crops with a
generator seeded from ``(seed, frame index)``, so a frame's noise depends only on those.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["NoiseBank", "apply_jpeg", "line_kernel", "motion_blur", "vignette_gain_map"]

_MAX_KERNEL_PX = 9


def line_kernel(dx_px: float, dy_px: float) -> np.ndarray:
    """A normalised linear motion-blur kernel for a displacement ``(dx, dy)`` pixels."""
    length = math.hypot(dx_px, dy_px)
    size = max(3, math.ceil(length) | 1)
    k = np.zeros((size, size), np.float32)
    c = (size - 1) / 2.0
    n = max(2, math.ceil(length * 2))
    for s in np.linspace(-0.5, 0.5, n):
        x, y = c + s * dx_px, c + s * dy_px
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        for xi, yi, w in (
            (x0, y0, (1 - fx) * (1 - fy)),
            (x0 + 1, y0, fx * (1 - fy)),
            (x0, y0 + 1, (1 - fx) * fy),
            (x0 + 1, y0 + 1, fx * fy),
        ):
            if 0 <= xi < size and 0 <= yi < size:
                k[yi, xi] += w
    return k / k.sum()


def motion_blur(img: np.ndarray, dx_px: float, dy_px: float) -> np.ndarray:
    """Blur ``img`` along ``(dx, dy)``; long blurs are split into passes of short kernels."""
    length = math.hypot(dx_px, dy_px)
    if length < 1.0:
        return img
    passes = max(1, math.ceil(length / _MAX_KERNEL_PX))
    # n passes of length L/sqrt(n) give about the spread of one pass of length L.
    scale = 1.0 / math.sqrt(passes)
    k = line_kernel(dx_px * scale, dy_px * scale)
    out = img
    for _ in range(passes):
        out = cv2.filter2D(out, -1, k, borderType=cv2.BORDER_REFLECT)
    return out


def vignette_gain_map(
    width_px: int, height_px: int, strength: float, tint_bgr: tuple[float, float, float]
) -> tuple[np.ndarray, float]:
    """A uint8 gain map (H, W, 3) and the factor that turns its 255 into the peak gain.

    ``cv2.multiply(img, map, scale=gain * factor / 255)`` applies gain, tint and vignetting.
    """
    yy, xx = np.mgrid[0:height_px, 0:width_px].astype(np.float32)
    r2 = ((xx - width_px / 2) / (width_px / 2)) ** 2 + ((yy - height_px / 2) / (height_px / 2)) ** 2
    v = 1.0 - strength * np.clip(r2 / 2.0, 0.0, 1.0) ** 1.2
    tint = np.asarray(tint_bgr, np.float32)
    g = v[..., None] * tint
    peak = float(g.max())
    return np.round(255.0 * g / peak).astype(np.uint8), peak


class NoiseBank:
    """Gaussian read noise as saturating add/subtract of pre-drawn uint8 banks."""

    MARGIN = 64

    def __init__(self, width_px: int, height_px: int, std: float, seed: int) -> None:
        rng = np.random.default_rng([seed, 5])
        shape = (height_px + self.MARGIN, width_px + self.MARGIN, 3)
        noise = rng.normal(0.0, std, size=shape).astype(np.float32)
        self.pos = np.clip(np.round(noise), 0, 255).astype(np.uint8)
        self.neg = np.clip(np.round(-noise), 0, 255).astype(np.uint8)
        self.std = std

    def apply(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Add noise to ``img`` using crop offsets drawn from ``rng``."""
        if self.std <= 0:
            return img
        h, w = img.shape[:2]
        oy, ox = (int(v) for v in rng.integers(0, self.MARGIN, size=2))
        qy, qx = (int(v) for v in rng.integers(0, self.MARGIN, size=2))
        out = cv2.add(img, self.pos[oy : oy + h, ox : ox + w])
        return cv2.subtract(out, self.neg[qy : qy + h, qx : qx + w])


def apply_jpeg(img: np.ndarray, quality: int) -> np.ndarray:
    """Round-trip ``img`` through JPEG at ``quality`` (compression artefacts)."""
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        return img
    out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return img if out is None else out
