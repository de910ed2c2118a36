"""AlexNet backbone of SiamAPN (spec section 2): layer-4 and layer-5 feature maps."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["AlexNet"]

_WIDTHS = (3, 96, 256, 384, 384, 256)


class AlexNet(nn.Module):
    """Five unpadded blocks, total stride 8; ``forward`` returns (layer4, layer5).

    Sub-module indices match the official checkpoint: in layers 1 and 2 the order is
    conv (.0), BN (.1), max-pool (.2), ReLU (.3). Layers 1 and 2 are frozen.
    """

    def __init__(self) -> None:
        super().__init__()
        c = _WIDTHS
        self.layer1 = nn.Sequential(
            nn.Conv2d(c[0], c[1], kernel_size=11, stride=2),
            nn.BatchNorm2d(c[1]),
            nn.MaxPool2d(kernel_size=3, stride=2),
            nn.ReLU(inplace=True),
        )
        self.layer2 = nn.Sequential(
            nn.Conv2d(c[1], c[2], kernel_size=5),
            nn.BatchNorm2d(c[2]),
            nn.MaxPool2d(kernel_size=3, stride=2),
            nn.ReLU(inplace=True),
        )
        self.layer3 = nn.Sequential(
            nn.Conv2d(c[2], c[3], kernel_size=3), nn.BatchNorm2d(c[3]), nn.ReLU(inplace=True)
        )
        self.layer4 = nn.Sequential(
            nn.Conv2d(c[3], c[4], kernel_size=3), nn.BatchNorm2d(c[4]), nn.ReLU(inplace=True)
        )
        self.layer5 = nn.Sequential(nn.Conv2d(c[4], c[5], kernel_size=3), nn.BatchNorm2d(c[5]))
        for layer in (self.layer1, self.layer2):
            for p in layer.parameters():
                p.requires_grad = False

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return the layer-4 (384 ch) and layer-5 (256 ch) maps of image batch ``x``."""
        x = self.layer3(self.layer2(self.layer1(x)))
        f4 = self.layer4(x)
        f5 = self.layer5(f4)
        return f4, f5
