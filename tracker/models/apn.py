"""Anchor proposal network (``grader``, spec section 3)."""

from __future__ import annotations

import torch
from torch import nn

from tracker.models.correlation import xcorr_depthwise

__all__ = ["APN"]


def _conv_bn_relu(channels: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(channels, channels, kernel_size=3),
        nn.BatchNorm2d(channels),
        nn.ReLU(inplace=True),
    )


class APN(nn.Module):
    """Correlates search and template layer-4 maps and predicts the anchor map ``D``.

    ``conv2`` acts on the template only, so :meth:`template_kernel` is computed once per
    target; :meth:`forward` takes that kernel.
    """

    def __init__(self, channels: int = 384) -> None:
        super().__init__()
        self.conv1 = _conv_bn_relu(channels)
        self.conv2 = _conv_bn_relu(channels)
        self.conv_shape = nn.Sequential(
            nn.Conv2d(channels, channels, kernel_size=3, padding=1),
            nn.BatchNorm2d(channels),
            nn.ReLU(inplace=True),
            nn.Conv2d(channels, 4, kernel_size=3, padding=1),
        )
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.normal_(m.weight, std=0.01)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def template_kernel(self, z4: torch.Tensor) -> torch.Tensor:
        """Template-side conv (``conv2``) on the template layer-4 map: 384x8x8 -> 384x6x6."""
        out: torch.Tensor = self.conv2(z4)
        return out

    def forward(self, x4: torch.Tensor, kernel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return (``D`` 4x21x21, correlation map ``A`` 384x21x21) for search map ``x4``."""
        corr = xcorr_depthwise(self.conv1(x4), kernel)
        shape: torch.Tensor = self.conv_shape(corr)
        return shape, corr
