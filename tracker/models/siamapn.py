"""The SiamAPN network: backbone, anchor proposal network and heads (spec sections 2-4),
on the official AlexNet or on a mobile backbone with NanoTrack's architecture.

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
from tracker.models.mobilenet import NanoTrackBackbone

__all__ = [
    "BACKBONES",
    "MOBILE_BACKBONES",
    "HeadOutputs",
    "SiamAPN",
    "SiamAPNConfig",
    "TemplateFeatures",
    "build_siamapn",
]


MOBILE_BACKBONES = {"nanotrack_v2": "v2", "nanotrack_v3": "v3"}
BACKBONES = ("alexnet", *MOBILE_BACKBONES)


@dataclass(frozen=True)
class SiamAPNConfig:
    """Architecture parameters of SiamAPN; the defaults are the official model.

    ``backbone``: ``alexnet`` (the official network, stride 8, 127/287 crops, a 21 x 21
    map) or a mobile backbone with NanoTrack's architecture, ``nanotrack_v2`` (blocks
    0-8) or ``nanotrack_v3`` (0-9): stride 16, 127/255 crops, an 11 x 11 map. The mobile
    models keep every SiamAPN stage: the anchor proposal network on the shallower level
    (the output of block ``shallow_block``), the fusion, the three classification branches
    and the regression against the proposed anchors; ``apn_channels`` and
    ``head_channels`` are their widths (32, 64, 96, ... for the GroupNorms' 32 groups).
    """

    backbone: str = "alexnet"
    apn_channels: int = 384
    head_channels: int = 256
    shallow_block: int = 6  # mobile backbones only

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.backbone!r}: one of {list(BACKBONES)}")
        for name in ("apn_channels", "head_channels"):
            value = getattr(self, name)
            if value < 32 or value % 32:
                raise ValueError(f"{name} must be a positive multiple of 32, got {value}")

    @property
    def mobile(self) -> bool:
        """True for the NanoTrack-architecture backbones."""
        return self.backbone in MOBILE_BACKBONES

    @property
    def stride_px(self) -> int:
        """Total stride of the backbone (and cell pitch of the score map)."""
        return 16 if self.mobile else 8

    @property
    def exemplar_size_px(self) -> int:
        """The template crop the model is built for."""
        return 127

    @property
    def instance_size_px(self) -> int:
        """The search crop the model is built for."""
        return 255 if self.mobile else 287

    @property
    def search_padding(self) -> int:
        """Padding of the search-side convs: the score map gains this many cells a side."""
        return 1 if self.mobile else 0

    @property
    def shape_scale_px(self) -> float:
        """The divisor of the APN distances ``D``: half the native search crop (143 px
        officially, 127 for the mobile models)."""
        return float(self.instance_size_px // 2)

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

    ``z4``/``z5`` are the shallow and deep backbone maps (officially 384x8x8 and 256x6x6
    at 127); ``apn_kernel`` and ``head_kernel`` are ``grader.conv2`` and ``new.conv2`` on
    them.
    """

    z4: torch.Tensor
    z5: torch.Tensor
    apn_kernel: torch.Tensor
    head_kernel: torch.Tensor


@dataclass(frozen=True)
class HeadOutputs:
    """Network outputs for search crops, each (B, C, S, S): 21 x 21 officially at 287.

    ``cls1``/``cls2``: 2 channels (background, foreground) logits; ``cls3``: 1-channel
    centre-ness logit; ``loc``: (dx, dy, dw, dh); ``shape``: the APN anchor map ``D``
    (left, right, top, bottom distances divided by ``SiamAPNConfig.shape_scale_px``).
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
        cfg = self.config
        backbone: nn.Module
        if cfg.mobile:
            mobile = NanoTrackBackbone(MOBILE_BACKBONES[cfg.backbone], cfg.shallow_block)
            shallow, deep = mobile.shallow_channels, mobile.deep_channels
            backbone = mobile
        else:
            backbone, shallow, deep = AlexNet(), 384, 256
            if (cfg.apn_channels, cfg.head_channels) != (shallow, deep):
                raise ValueError("the AlexNet SiamAPN has 384 APN and 256 head channels")
        self.backbone = backbone
        pad = cfg.search_padding
        self.grader = APN(cfg.apn_channels, in_channels=shallow, search_padding=pad)
        self.new = ClsAndLoc(
            cfg.head_channels, cfg.apn_channels, in_channels=deep, search_padding=pad
        )
        # Tuned inference constants that came with the weights (tracker.TrackerConfig.for_model)
        self.inference_defaults: dict[str, Any] = {}

    def template(self, z: torch.Tensor) -> TemplateFeatures:
        """Template features of exemplar crops ``z`` (B,3,127,127, BGR 0..255)."""
        return self.template_from_maps(self.backbone(z))

    def template_from_maps(self, maps: tuple[torch.Tensor, torch.Tensor]) -> TemplateFeatures:
        """Template features from the exemplar's (shallow, deep) backbone maps."""
        z4, z5 = maps
        return TemplateFeatures(
            z4=z4,
            z5=z5,
            apn_kernel=self.grader.template_kernel(z4),
            head_kernel=self.new.template_kernel(z5),
        )

    def track(self, x: torch.Tensor, template: TemplateFeatures) -> HeadOutputs:
        """Head outputs for search crops ``x`` (B,3,H,W) against cached ``template``."""
        return self.track_from_maps(self.backbone(x), template)

    def track_from_maps(
        self, maps: tuple[torch.Tensor, torch.Tensor], template: TemplateFeatures
    ) -> HeadOutputs:
        """Head outputs from the search crops' (shallow, deep) backbone maps."""
        x4, x5 = maps
        shape, apn_corr = self.grader(x4, template.apn_kernel)
        cls1, cls2, cls3, loc = self.new(x5, template.head_kernel, apn_corr)
        return HeadOutputs(cls1=cls1, cls2=cls2, cls3=cls3, loc=loc, shape=shape)

    def forward(
        self,
        template_img: torch.Tensor,
        search_img: torch.Tensor,
        maps: tuple[tuple[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
        | None = None,
    ) -> HeadOutputs:
        """Training forward: full batch of template and search crops, with gradients.

        ``maps`` (the template's and the search's backbone maps, already computed, e.g.
        under ``no_grad`` for a frozen backbone) skip the backbone.
        """
        if maps is None:
            return self.track(search_img, self.template(template_img))
        return self.track_from_maps(maps[1], self.template_from_maps(maps[0]))


def build_siamapn(config: SiamAPNConfig | None = None) -> SiamAPN:
    """A randomly initialised SiamAPN, initialised as in the official code."""
    return SiamAPN(config)
