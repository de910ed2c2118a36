"""Depth-wise cross-correlation shared by the APN and the heads."""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["xcorr_depthwise"]


def xcorr_depthwise(search: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """Correlate each channel of ``search`` (B,C,H,W) with the same channel of ``kernel``.

    Valid correlation, stride 1, per sample: output is (B, C, H-h+1, W-w+1). A kernel
    batch of 1 is broadcast over the search batch.
    """
    batch, channels = search.shape[0], search.shape[1]
    if kernel.shape[0] == 1 and batch > 1:
        kernel = kernel.expand(batch, *kernel.shape[1:])
    x = search.reshape(1, batch * channels, search.shape[2], search.shape[3])
    k = kernel.reshape(batch * channels, 1, kernel.shape[2], kernel.shape[3])
    out = F.conv2d(x, k, groups=batch * channels)
    return out.reshape(batch, channels, out.shape[2], out.shape[3])
