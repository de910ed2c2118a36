"""The SiamAPN network: backbone, anchor proposal network and heads (spec sections 2-4).

The model holds no per-sequence state: :meth:`SiamAPN.template` returns the template
features (including the template-side convs of the APN and the heads) and the caller
passes them back to :meth:`SiamAPN.track` for every search crop.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import torch
from torch import nn

from tracker.models.apn import APN
from tracker.models.backbone import AlexNet
from tracker.models.heads import ClsAndLoc

__all__ = [
    "HeadOutputs",
    "SiamAPN",
    "SiamAPNConfig",
    "TemplateFeatures",
    "build_siamapn",
]


@dataclass(frozen=True)
class SiamAPNConfig:
    """Architecture parameters of SiamAPN (the official model uses the defaults)."""

    backbone: str = "alexnet"
    apn_channels: int = 384
    head_channels: int = 256

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, stored in checkpoints."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SiamAPNConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown SiamAPN model_config keys: {sorted(unknown)}")
        return cls(**data)


@dataclass(frozen=True)
class TemplateFeatures:
    """Per-target template features computed once by :meth:`SiamAPN.template`.

    ``z4``/``z5`` are the backbone maps (384x8x8, 256x6x6 at 127); ``apn_kernel`` and
    ``head_kernel`` are the outputs of ``grader.conv2`` and ``new.conv2`` on them.
    """

    z4: torch.Tensor
    z5: torch.Tensor
    apn_kernel: torch.Tensor
    head_kernel: torch.Tensor


@dataclass(frozen=True)
class HeadOutputs:
    """Network outputs for one search crop, each (B, C, 21, 21) at 287.

    ``cls1``/``cls2``: 2 channels (background, foreground) logits; ``cls3``: 1-channel
    centre-ness logit; ``loc``: (dx, dy, dw, dh); ``shape``: the APN anchor map ``D``
    (left, right, top, bottom distances divided by 143).
    """

    cls1: torch.Tensor
    cls2: torch.Tensor
    cls3: torch.Tensor
    loc: torch.Tensor
    shape: torch.Tensor


class SiamAPN(nn.Module):
    """SiamAPN with the official module names (``backbone``, ``grader``, ``new``)."""

    def __init__(self, config: SiamAPNConfig | None = None) -> None:
        super().__init__()
        self.config = config or SiamAPNConfig()
        if self.config.backbone != "alexnet":
            raise ValueError(f"unsupported backbone {self.config.backbone!r} (only 'alexnet')")
        self.backbone = AlexNet()
        self.grader = APN(self.config.apn_channels)
        self.new = ClsAndLoc(self.config.head_channels, self.config.apn_channels)

    def template(self, z: torch.Tensor) -> TemplateFeatures:
        """Template features of exemplar crops ``z`` (B,3,127,127, BGR 0..255)."""
        z4, z5 = self.backbone(z)
        return TemplateFeatures(
            z4=z4,
            z5=z5,
            apn_kernel=self.grader.template_kernel(z4),
            head_kernel=self.new.template_kernel(z5),
        )

    def track(self, x: torch.Tensor, template: TemplateFeatures) -> HeadOutputs:
        """Head outputs for search crops ``x`` (B,3,287,287) against cached ``template``."""
        x4, x5 = self.backbone(x)
        shape, apn_corr = self.grader(x4, template.apn_kernel)
        cls1, cls2, cls3, loc = self.new(x5, template.head_kernel, apn_corr)
        return HeadOutputs(cls1=cls1, cls2=cls2, cls3=cls3, loc=loc, shape=shape)

    def forward(self, template_img: torch.Tensor, search_img: torch.Tensor) -> HeadOutputs:
        """Training forward: full batch of template and search crops, with gradients."""
        return self.track(search_img, self.template(template_img))


def build_siamapn(config: SiamAPNConfig | None = None) -> SiamAPN:
    """A randomly initialised SiamAPN, initialised as in the official code."""
    return SiamAPN(config)
