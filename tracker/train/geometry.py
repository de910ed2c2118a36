"""Batched box geometry for training: APN anchors, IoU and regression decoding.

Everything is in search-patch pixels (0..search_size-1), boxes as corners
``(x1, y1, x2, y2)`` or centre/size ``(cx, cy, w, h)``, on tensors shaped
``(..., 4)``. The anchor layout is the one of spec section 3: cell ``(i, j)`` sits at
``(stride*j + offset, stride*i + offset)`` and ``D`` holds the distances to the left,
right, top and bottom sides divided by ``search_size // 2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = [
    "AnchorGrid",
    "anchors_from_shape_map",
    "box_iou_corners",
    "center_to_corners",
    "corners_to_center",
    "decode_loc",
]


@dataclass(frozen=True)
class AnchorGrid:
    """The score-map layout in search-patch pixels (official values by default)."""

    search_size_px: int = 287
    stride_px: int = 8
    offset_px: int = 63
    size: int = 21

    @property
    def scale_px(self) -> float:
        """The divisor of the APN distances (``search_size // 2``, 143 officially)."""
        return float(self.search_size_px // 2)

    def cell_centres(self, device: torch.device | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Pixel centres ``(px, py)`` of every cell, each ``(size, size)`` (row = y)."""
        idx = torch.arange(self.size, dtype=torch.float32, device=device)
        coord = self.stride_px * idx + self.offset_px
        py, px = torch.meshgrid(coord, coord, indexing="ij")
        return px, py


def anchors_from_shape_map(shape_map: torch.Tensor, grid: AnchorGrid) -> torch.Tensor:
    """Anchors ``(B, size*size, 4)`` as ``cx, cy, w, h`` in absolute patch pixels.

    ``shape_map`` is the APN output ``D`` shaped ``(B, 4, size, size)``; it is detached,
    so no gradient flows from the anchors into the APN (as in the official code).
    """
    d = shape_map.detach().float() * grid.scale_px
    left, right, top, bottom = d[:, 0], d[:, 1], d[:, 2], d[:, 3]
    px, py = grid.cell_centres(shape_map.device)
    cx = px + (right - left) / 2
    cy = py + (bottom - top) / 2
    w = left + right
    h = top + bottom
    return torch.stack([cx, cy, w, h], dim=-1).reshape(shape_map.shape[0], -1, 4)


def center_to_corners(box: torch.Tensor) -> torch.Tensor:
    """``(cx, cy, w, h)`` to ``(x1, y1, x2, y2)``."""
    cx, cy, w, h = box.unbind(-1)
    return torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], dim=-1)


def corners_to_center(box: torch.Tensor) -> torch.Tensor:
    """``(x1, y1, x2, y2)`` to ``(cx, cy, w, h)``."""
    x1, y1, x2, y2 = box.unbind(-1)
    return torch.stack([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1], dim=-1)


def box_iou_corners(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """Element-wise IoU of corner boxes (broadcasting); degenerate boxes have IoU 0."""
    aw = (a[..., 2] - a[..., 0]).clamp(min=0)
    ah = (a[..., 3] - a[..., 1]).clamp(min=0)
    bw = (b[..., 2] - b[..., 0]).clamp(min=0)
    bh = (b[..., 3] - b[..., 1]).clamp(min=0)
    iw = (torch.minimum(a[..., 2], b[..., 2]) - torch.maximum(a[..., 0], b[..., 0])).clamp(min=0)
    ih = (torch.minimum(a[..., 3], b[..., 3]) - torch.maximum(a[..., 1], b[..., 1])).clamp(min=0)
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return inter / union.clamp(min=eps)


def decode_loc(loc: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
    """Refine anchors ``(..., 4)`` cx,cy,w,h by regression ``(..., 4)`` dx,dy,dw,dh (spec 5)."""
    acx, acy, aw, ah = anchors.unbind(-1)
    dx, dy, dw, dh = loc.unbind(-1)
    return torch.stack([dx * aw + acx, dy * ah + acy, torch.exp(dw) * aw, torch.exp(dh) * ah], -1)
