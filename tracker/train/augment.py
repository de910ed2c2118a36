"""Photometric augmentation: the official colour offset and motion blur, and optional
domain randomisation (brightness, contrast, saturation, grey, noise) for synthetic data.

All functions take a ``numpy.random.Generator`` and a float32 BGR image in 0..255.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["PhotometricConfig", "color_offset", "domain_randomise", "motion_blur"]

# Principal components of natural-image RGB colour (Krizhevsky et al. 2012), 0..1 scale.
_PCA_EIGVAL = np.array([0.2175, 0.0188, 0.0045])
_PCA_EIGVEC = np.array(
    [[-0.5675, 0.7192, 0.4009], [-0.5808, -0.0045, -0.8140], [-0.5836, -0.6948, 0.4203]]
)


@dataclass(frozen=True)
class PhotometricConfig:
    """Probabilities and strengths; the defaults are the official recipe plus nothing."""

    color_std: float = 0.1
    blur_prob: float = 0.2
    blur_max_px: int = 21
    brightness: float = 0.0
    contrast: float = 0.0
    saturation: float = 0.0
    gray_prob: float = 0.0
    noise_std: float = 0.0


def color_offset(image: np.ndarray, rng: np.random.Generator, std: float) -> np.ndarray:
    """Add one PCA-direction colour offset to the whole image (always applied officially)."""
    if std <= 0:
        return image
    alpha = rng.normal(0.0, std, 3)
    rgb = _PCA_EIGVEC @ (alpha * _PCA_EIGVAL) * 255.0
    return image + rgb[::-1].astype(np.float32)


def motion_blur(image: np.ndarray, rng: np.random.Generator, max_px: int) -> np.ndarray:
    """Convolve with a line kernel of random length (5..max_px) and direction."""
    length = int(rng.integers(5, max(6, max_px + 1)))
    kernel = np.zeros((length, length), dtype=np.float32)
    angle = rng.uniform(0, np.pi)
    c = (length - 1) / 2
    for t in np.linspace(-c, c, 2 * length):
        x = round(c + t * np.cos(angle))
        y = round(c + t * np.sin(angle))
        kernel[y, x] = 1.0
    kernel /= kernel.sum()
    return cv2.filter2D(image, -1, kernel)


def domain_randomise(
    image: np.ndarray, rng: np.random.Generator, cfg: PhotometricConfig
) -> np.ndarray:
    """Brightness, contrast, saturation, grey and sensor noise, each if enabled."""
    out = image
    if cfg.brightness > 0:
        out = out + np.float32(rng.uniform(-cfg.brightness, cfg.brightness) * 255.0)
    if cfg.contrast > 0:
        mean = out.mean()
        out = (out - mean) * np.float32(1.0 + rng.uniform(-cfg.contrast, cfg.contrast)) + mean
    if cfg.saturation > 0:
        gray = out.mean(axis=2, keepdims=True)
        factor = 1.0 + rng.uniform(-cfg.saturation, cfg.saturation)
        out = gray + (out - gray) * np.float32(factor)
    if cfg.gray_prob > 0 and rng.random() < cfg.gray_prob:
        out = np.repeat(out.mean(axis=2, keepdims=True), 3, axis=2)
    if cfg.noise_std > 0:
        sigma = rng.uniform(0, cfg.noise_std) * 255.0
        out = out + rng.normal(0.0, sigma, out.shape).astype(np.float32)
    return np.clip(out, 0, 255).astype(np.float32)
