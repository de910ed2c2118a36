"""Feature fusion and the classification / regression heads (``new``, spec section 4)."""

from __future__ import annotations

import torch
from torch import nn

from tracker.models.correlation import xcorr_depthwise

__all__ = ["ClsAndLoc"]


def _conv_gn_relu(c_in: int, c_out: int) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, 3, padding=1), nn.GroupNorm(32, c_out), nn.ReLU(inplace=True)]


def _conv_bn_relu(c_in: int, c_out: int, padding: int = 0) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, kernel_size=3, padding=padding),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class ClsAndLoc(nn.Module):
    """Fuses the deep-level correlation with the APN map and predicts cls1/cls2/cls3/loc.

    ``conv2`` acts on the template only (see :meth:`template_kernel`). ``in_channels`` is
    the width of the deep backbone level (officially 256, the head width itself);
    ``search_padding`` pads the search-side ``conv1`` as in :class:`tracker.models.apn.APN`.
    """

    def __init__(
        self,
        channels: int = 256,
        apn_channels: int = 384,
        in_channels: int | None = None,
        search_padding: int = 0,
    ) -> None:
        super().__init__()
        c = channels
        c_in = channels if in_channels is None else in_channels
        self.conv1 = _conv_bn_relu(c_in, c, search_padding)
        self.conv2 = _conv_bn_relu(c_in, c)
        self.convloc = nn.Sequential(
            *_conv_gn_relu(c, c), *_conv_gn_relu(c, c), nn.Conv2d(c, 4, 3, padding=1)
        )
        self.convcls = nn.Sequential(*_conv_gn_relu(c, c), *_conv_gn_relu(c, c))
        self.conv_offset = nn.Sequential(*_conv_gn_relu(apn_channels, c), nn.Conv2d(c, c, 3))
        self.add = nn.ConvTranspose2d(2 * c, c, kernel_size=3, stride=1)
        self.resize = nn.Sequential(*_conv_gn_relu(c, c), nn.Conv2d(c, c, 3))
        self.cls1 = nn.Conv2d(c, 2, 3, padding=1)
        self.cls2 = nn.Conv2d(c, 2, 3, padding=1)
        self.cls3 = nn.Conv2d(c, 1, 3, padding=1)
        self.relu = nn.ReLU(inplace=True)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.normal_(m.weight, std=0.01)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def template_kernel(self, z5: torch.Tensor) -> torch.Tensor:
        """Template-side conv (``conv2``) on the template's deep map (official: the layer-5
        map, 256x6x6 -> 256x4x4)."""
        out: torch.Tensor = self.conv2(z5)
        return out

    def forward(
        self, x5: torch.Tensor, kernel: torch.Tensor, apn_corr: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Return the (cls1, cls2, cls3, loc) maps for the search deep map ``x5`` (official:
        each 21x21)."""
        corr = xcorr_depthwise(self.conv1(x5), kernel)
        fused = torch.cat((self.resize(corr), self.conv_offset(apn_corr)), dim=1)
        feat = self.add(self.relu(fused))
        cls_feat = self.convcls(feat)
        loc: torch.Tensor = self.convloc(feat)
        return self.cls1(cls_feat), self.cls2(cls_feat), self.cls3(cls_feat), loc
