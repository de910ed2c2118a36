"""Anchor proposal network (``grader``, spec section 3)."""

from __future__ import annotations

import torch
from torch import nn

from tracker.models.correlation import xcorr_depthwise

__all__ = ["APN"]


def _conv_bn_relu(c_in: int, c_out: int, padding: int = 0) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, kernel_size=3, padding=padding),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class APN(nn.Module):
    """Correlates the search and template shallow maps and predicts the anchor map ``D``.

    ``conv2`` acts on the template only, so :meth:`template_kernel` is computed once per
    target; :meth:`forward` takes that kernel. ``in_channels`` is the width of the
    backbone level (officially 384, the APN width itself); ``search_padding`` pads the
    search-side ``conv1`` (0 officially), which widens the score map by one cell a side.
    """

    def __init__(
        self, channels: int = 384, in_channels: int | None = None, search_padding: int = 0
    ) -> None:
        super().__init__()
        c_in = channels if in_channels is None else in_channels
        self.conv1 = _conv_bn_relu(c_in, channels, search_padding)
        self.conv2 = _conv_bn_relu(c_in, channels)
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
        """Template-side conv (``conv2``) on the template's shallow map (official: the
        layer-4 map, 384x8x8 -> 384x6x6)."""
        out: torch.Tensor = self.conv2(z4)
        return out

    def forward(self, x4: torch.Tensor, kernel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return (``D``, correlation map ``A``) for search map ``x4`` (official: 4x21x21
        and 384x21x21)."""
        corr = xcorr_depthwise(self.conv1(x4), kernel)
        shape: torch.Tensor = self.conv_shape(corr)
        return shape, corr
