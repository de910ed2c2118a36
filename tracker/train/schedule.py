"""The per-epoch learning-rate table and the backbone freezing schedule (spec section 8)."""

from __future__ import annotations

from typing import Any

import numpy as np
from torch import nn

from tracker.train.config import LAYERS, MOBILE_LAYERS, BackboneSchedule, OptimConfig

__all__ = [
    "EpochLRSchedule",
    "apply_backbone_phase",
    "backbone_layer_names",
    "trainable_backbone_layers",
]


class EpochLRSchedule:
    """Geometric warm-up then log-spaced decay; constant within an epoch.

    With the official values: 0.0025 at epoch 0 rising to 0.005 at epoch 5, then down
    to 0.00025 at epoch 49 (the head rate; the backbone group gets ``backbone_lr_mult``).
    """

    def __init__(self, optim: OptimConfig, epochs: int) -> None:
        self.optim = optim
        self.epochs = epochs
        warm = optim.warmup_epochs
        if warm > 0:
            ratio = (optim.lr_start / optim.warmup_lr_start) ** (1.0 / warm)
            warmup = [optim.warmup_lr_start * ratio**k for k in range(warm)]
        else:
            warmup = []
        decay = np.logspace(np.log10(optim.lr_start), np.log10(optim.lr_end), epochs - warm)
        self.table = [float(v) for v in (*warmup, *decay)]

    def lr(self, epoch: int) -> float:
        """Head learning rate of ``epoch`` (the last value beyond the end)."""
        return self.table[min(max(epoch, 0), len(self.table) - 1)]

    def state_dict(self) -> dict[str, Any]:
        """The table and what produced it (the schedule itself has no mutable state)."""
        return {"table": list(self.table), "epochs": self.epochs}


def trainable_backbone_layers(schedule: BackboneSchedule, epoch: int) -> tuple[str, ...]:
    """Backbone layers that train in ``epoch``."""
    return schedule.trainable_layers if epoch >= schedule.unfreeze_epoch else ()


def backbone_layer_names(backbone: nn.Module) -> tuple[str, ...]:
    """The freezable layers of ``backbone``: AlexNet's ``layerN`` or the mobile ``features.N``."""
    names = [n for n in LAYERS if hasattr(backbone, n)]
    if names:
        return tuple(names)
    return tuple(n for n in MOBILE_LAYERS if _has_submodule(backbone, n))


def _has_submodule(module: nn.Module, name: str) -> bool:
    try:
        module.get_submodule(name)
    except AttributeError:
        return False
    return True


def apply_backbone_phase(backbone: nn.Module, trainable: tuple[str, ...]) -> None:
    """Set ``requires_grad`` per layer and put frozen layers' BatchNorms in eval mode.

    Call after ``model.train()``: frozen layers keep their running statistics.
    """
    for name in backbone_layer_names(backbone):
        layer = backbone.get_submodule(name)
        on = name in trainable
        for p in layer.parameters():
            p.requires_grad = on
        for m in layer.modules():
            if isinstance(m, nn.modules.batchnorm._BatchNorm):
                m.train(on)
