"""Anchors from the APN map ``D`` and regression decoding (spec sections 3 and 5).

Cell ``(i, j)`` of the 21x21 map (row ``i`` = y, column ``j`` = x, flat index
``k = i*21 + j``) is centred at ``stride*(j - 10)``, ``stride*(i - 10)`` pixels from the
search-patch centre (absolute patch pixels ``8*j + 63`` at 287). ``D`` holds the distances
from the cell centre to the left, right, top and bottom box sides divided by
``SHAPE_SCALE`` (143 = 287 // 2); they are used as they are (no exp, no clamp).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "PATCH_CENTRE_PX",
    "SHAPE_SCALE",
    "STRIDE",
    "anchors_from_shape",
    "cell_offsets",
    "decode_boxes",
]

STRIDE = 8
SHAPE_SCALE = 143.0
PATCH_CENTRE_PX = 143.0


def cell_offsets(size: int = 21, stride: int = STRIDE) -> tuple[np.ndarray, np.ndarray]:
    """Flat (size*size,) x and y offsets of the cell centres from the patch centre, px."""
    centre = (size - 1) / 2.0
    line = (np.arange(size, dtype=np.float64) - centre) * stride
    xs = np.tile(line, size)
    ys = np.repeat(line, size)
    return xs, ys


def anchors_from_shape(
    shape: np.ndarray, stride: int = STRIDE, scale: float = SHAPE_SCALE, relative: bool = True
) -> np.ndarray:
    """Anchors ``(..., N, 4)`` as (cx, cy, w, h) from ``D`` shaped ``(..., 4, S, S)``.

    With ``relative`` the centres are relative to the patch centre (inference); otherwise
    absolute search-patch pixels (training adds 143).
    """
    d = np.asarray(shape, dtype=np.float64)
    if d.ndim < 3 or d.shape[-3] != 4 or d.shape[-1] != d.shape[-2]:
        raise ValueError(f"D must be shaped (..., 4, S, S), got {d.shape}")
    size = d.shape[-1]
    flat = d.reshape(*d.shape[:-2], size * size) * scale
    left, right, top, bottom = flat[..., 0, :], flat[..., 1, :], flat[..., 2, :], flat[..., 3, :]
    xs, ys = cell_offsets(size, stride)
    if not relative:
        xs = xs + PATCH_CENTRE_PX
        ys = ys + PATCH_CENTRE_PX
    cx = xs + (right - left) / 2.0
    cy = ys + (bottom - top) / 2.0
    return np.stack((cx, cy, left + right, top + bottom), axis=-1)


def decode_boxes(loc: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Refine ``anchors`` (..., N, 4) with ``loc`` (..., 4, S, S): boxes (..., N, 4) cx,cy,w,h.

    ``cx = dx*aw + acx``, ``cy = dy*ah + acy``, ``w = exp(dw)*aw``, ``h = exp(dh)*ah``.
    """
    delta = np.asarray(loc, dtype=np.float64)
    delta = delta.reshape(*delta.shape[:-2], delta.shape[-2] * delta.shape[-1])
    a = np.asarray(anchors, dtype=np.float64)
    if a.shape[-2] != delta.shape[-1] or a.shape[-1] != 4:
        raise ValueError(f"anchors {a.shape} do not match loc {np.shape(loc)}")
    acx, acy, aw, ah = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    cx = delta[..., 0, :] * aw + acx
    cy = delta[..., 1, :] * ah + acy
    w = np.exp(delta[..., 2, :]) * aw
    h = np.exp(delta[..., 3, :]) * ah
    return np.stack((cx, cy, w, h), axis=-1)
