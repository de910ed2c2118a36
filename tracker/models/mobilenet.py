"""The MobileNetV3-style backbone of NanoTrack (Apache-2.0), as SiamAPN's mobile backbone.

The layout is NanoTrack's: a 3x3 stride-2 stem with hard-swish, then inverted residual
blocks (1x1 expansion, depth-wise k x k, optional squeeze-excite, 1x1 projection; a
residual where the shape allows), with the ``features.N.conv.M`` module names of its
``state_dict``, so the ``backbone.*`` tensors of ``nanotrackv2.pth`` (blocks 0-8) and
``nanotrackv3.pth`` (blocks 0-9) load key for key. Total stride 16: a 127 px exemplar
gives 8 x 8 maps, a 255 px search 16 x 16. Input: BGR pixels 0..255, no normalisation
(NanoTrack's convention, the same as SiamAPN's).

``forward`` returns two levels: the output of block ``shallow_block`` (the shallower
level, for the anchor proposal network) and the last block's (for the heads).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["BLOCKS", "NANOTRACK_VERSIONS", "BlockSpec", "NanoTrackBackbone"]


@dataclass(frozen=True)
class BlockSpec:
    """One inverted residual block: kernel, hidden (expanded) and output channels,
    squeeze-excite, hard-swish (else ReLU) and stride."""

    kernel: int
    hidden: int
    out: int
    se: bool
    hswish: bool
    stride: int


# NanoTrack's MobileNetV3-small cut at stride 16 (blocks 1..8 of v2; v3 adds block 9).
BLOCKS = (
    BlockSpec(3, 16, 16, True, False, 2),
    BlockSpec(3, 72, 24, False, False, 2),
    BlockSpec(3, 88, 24, False, False, 1),
    BlockSpec(5, 96, 40, True, True, 2),
    BlockSpec(5, 240, 40, True, True, 1),
    BlockSpec(5, 240, 40, True, True, 1),
    BlockSpec(5, 120, 48, True, True, 1),
    BlockSpec(5, 144, 48, True, True, 1),
    BlockSpec(5, 288, 96, True, True, 1),
)
# version -> number of inverted residual blocks after the stem
NANOTRACK_VERSIONS = {"v2": 8, "v3": 9}
_STEM_CHANNELS = 16


def _divisible_by_8(value: float) -> int:
    """The squeeze width rule of the reference MobileNetV3: nearest multiple of 8, >= 8."""
    rounded = max(8, int(value + 4) // 8 * 8)
    return rounded + 8 if rounded < 0.9 * value else rounded


class HardSwish(nn.Module):
    """``x * relu6(x + 3) / 6``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Apply hard-swish."""
        return F.hardswish(x)


class SqueezeExcite(nn.Module):
    """Channel gate: global mean, two linear layers (ReLU, hard-sigmoid), multiply."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        squeeze = _divisible_by_8(channels // 4)
        self.fc = nn.Sequential(
            nn.Linear(channels, squeeze),
            nn.ReLU(inplace=True),
            nn.Linear(squeeze, channels),
            nn.Hardsigmoid(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Gate the channels of ``x`` (B, C, H, W)."""
        gate = self.fc(x.mean(dim=(2, 3)))
        return x * gate[:, :, None, None]


def _activation(hswish: bool) -> nn.Module:
    return HardSwish() if hswish else nn.ReLU(inplace=True)


class InvertedResidual(nn.Module):
    """MobileNetV3 block with the reference implementation's sub-module indices."""

    def __init__(self, inp: int, spec: BlockSpec) -> None:
        super().__init__()
        k, hid, out = spec.kernel, spec.hidden, spec.out
        self.residual = spec.stride == 1 and inp == out
        pad = (k - 1) // 2
        gate: nn.Module = SqueezeExcite(hid) if spec.se else nn.Identity()
        depthwise = nn.Conv2d(hid, hid, k, spec.stride, pad, groups=hid, bias=False)
        layers: list[nn.Module]
        if inp == hid:  # no expansion: dw, BN, act, SE, pw, BN
            layers = [depthwise, nn.BatchNorm2d(hid), _activation(spec.hswish), gate]
        else:  # pw, BN, act, dw, BN, SE, act, pw, BN
            layers = [
                nn.Conv2d(inp, hid, 1, bias=False),
                nn.BatchNorm2d(hid),
                _activation(spec.hswish),
                depthwise,
                nn.BatchNorm2d(hid),
                gate,
                _activation(spec.hswish),
            ]
        layers += [nn.Conv2d(hid, out, 1, bias=False), nn.BatchNorm2d(out)]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Apply the block."""
        y: torch.Tensor = self.conv(x)
        return x + y if self.residual else y


class NanoTrackBackbone(nn.Module):
    """NanoTrack's backbone, returning (block ``shallow_block``, last block) maps."""

    def __init__(self, version: str = "v2", shallow_block: int = 6) -> None:
        super().__init__()
        if version not in NANOTRACK_VERSIONS:
            raise ValueError(f"unknown NanoTrack version {version!r}: {sorted(NANOTRACK_VERSIONS)}")
        blocks = NANOTRACK_VERSIONS[version]
        if not 1 <= shallow_block < blocks:
            raise ValueError(f"shallow_block must be in 1..{blocks - 1}, got {shallow_block}")
        stem = nn.Sequential(
            nn.Conv2d(3, _STEM_CHANNELS, 3, 2, 1, bias=False),
            nn.BatchNorm2d(_STEM_CHANNELS),
            HardSwish(),
        )
        layers: list[nn.Module] = [stem]
        inp = _STEM_CHANNELS
        for spec in BLOCKS[:blocks]:
            layers.append(InvertedResidual(inp, spec))
            inp = spec.out
        self.features = nn.Sequential(*layers)
        self.shallow_block = shallow_block
        self.shallow_channels = BLOCKS[shallow_block - 1].out
        self.deep_channels = inp

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The shallow and the deep map of image batch ``x`` (B, 3, H, W), stride 16."""
        shallow = x
        for index, block in enumerate(self.features):
            x = block(x)
            if index == self.shallow_block:
                shallow = x
        return shallow, x
