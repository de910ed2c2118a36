"""Preparing a SiamAPN model for inference at a given precision and device.

The tracker always works on its own copy of the model. ``fp32`` keeps the network as it
is (eval mode, channels-last layout, which is a pure memory-layout change). ``bf16`` and
``fp16`` fold every BatchNorm into the conv before it and cast the network to the reduced
dtype, in channels-last layout (the layout oneDNN's bf16 AMX kernels are fastest in).
GroupNorm and the correlations run in the same dtype; scores and boxes are decoded in
float64 from the float outputs. On a CPU, bf16 runs the search branch through
:class:`tracker.packed_graph.PackedSiamAPN` (weights reordered once, ReLUs fused) unless
``packed`` is False.
"""

from __future__ import annotations

import copy
from typing import Protocol

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from tracker.config import Precision
from tracker.models import SiamAPN
from tracker.models.siamapn import HeadOutputs, TemplateFeatures
from tracker.packed_graph import PackedSiamAPN, packed_convolution_available

__all__ = [
    "InferenceModel",
    "SiamAPNNetwork",
    "cpu_supports_bf16",
    "fold_batchnorm",
    "resolve_precision",
]

_DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16, "fp16": torch.float16}


def cpu_supports_bf16() -> bool:
    """True when oneDNN has native bf16 kernels on this CPU (AVX512-BF16 or AMX)."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def resolve_precision(precision: Precision, device: torch.device) -> str:
    """Concrete precision for ``device``: ``auto`` becomes fp16 (CUDA), bf16 or fp32 (CPU)."""
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "fp16"
    return "bf16" if cpu_supports_bf16() else "fp32"


def fold_batchnorm(model: nn.Module) -> nn.Module:
    """Fold every eval-mode BatchNorm2d that directly follows a Conv2d inside a Sequential."""
    for module in model.modules():
        if not isinstance(module, nn.Sequential):
            continue
        for i in range(len(module) - 1):
            conv, bn = module[i], module[i + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                module[i] = fuse_conv_bn_eval(conv, bn)
                module[i + 1] = nn.Identity()
    return model


class SiamAPNNetwork(Protocol):
    """What the tracker calls: SiamAPN's ``template`` and ``track``."""

    def template(self, z: torch.Tensor) -> TemplateFeatures:
        """Template features of exemplar crops."""
        ...

    def track(self, x: torch.Tensor, template: TemplateFeatures) -> HeadOutputs:
        """Head outputs of search crops against cached template features."""
        ...


class InferenceModel:
    """A SiamAPN network ready for inference, plus the input dtype and layout it wants.

    ``packed`` is True when the search branch runs as a :class:`PackedSiamAPN`.
    """

    def __init__(
        self, model: SiamAPN, precision: str, device: torch.device, packed: bool = True
    ) -> None:
        if precision not in _DTYPES:
            raise ValueError(f"unknown precision {precision!r}")
        if precision == "fp16" and device.type == "cpu":
            raise ValueError("fp16 inference needs a CUDA device; use bf16 or fp32 on CPU")
        self.precision = precision
        self.device = device
        self.dtype = _DTYPES[precision]
        net = copy.deepcopy(model).eval()
        if precision != "fp32":
            fold_batchnorm(net)
        net = net.to(device=device, dtype=self.dtype)
        net = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        self.config = model.config
        self.inference_defaults = dict(model.inference_defaults)
        self.packed = bool(
            packed
            and not model.config.mobile  # the packed graph is the AlexNet network's
            and precision == "bf16"
            and device.type == "cpu"
            and cpu_supports_bf16()  # oneDNN's native bf16; elsewhere the plain graph
            and packed_convolution_available()
        )
        self.net: SiamAPNNetwork = PackedSiamAPN(net) if self.packed else net

    def to_input(self, crop: torch.Tensor) -> torch.Tensor:
        """A 1x3xHxW crop (uint8 or float, BGR 0..255) in the network's device, dtype and
        layout; one copy when the crop already has channels-last strides."""
        return crop.to(device=self.device, dtype=self.dtype, memory_format=torch.channels_last)
