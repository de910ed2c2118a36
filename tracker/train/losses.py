"""The SiamAPN training loss (spec section 8), on head outputs and labels.

Total = loc_weight*(w_l1*L1 + w_iou*IoU) + cls_weight*(w1*cls1 + w2*cls2 + w3*cls3)
+ shape_weight*APN, with the official values all 1.0 except ``w1 = 1.2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch
import torch.nn.functional as F

from tracker.train.geometry import box_iou_corners, center_to_corners, decode_loc
from tracker.train.labels import AnchorTargets, StaticTargets

__all__ = [
    "HeadOutputsLike",
    "LossBreakdown",
    "LossWeights",
    "apn_loss",
    "balanced_cross_entropy",
    "centerness_loss",
    "iou_loss",
    "loc_l1_loss",
    "siamapn_loss",
]


class HeadOutputsLike(Protocol):
    """What the loss reads from the model's head outputs (all ``(B, C, S, S)``)."""

    cls1: torch.Tensor
    cls2: torch.Tensor
    cls3: torch.Tensor
    loc: torch.Tensor
    shape: torch.Tensor


@dataclass(frozen=True)
class LossWeights:
    """Weights of the loss terms (official yaml values)."""

    cls1: float = 1.2
    cls2: float = 1.0
    cls3: float = 1.0
    loc_l1: float = 1.0
    loc_iou: float = 1.0
    cls: float = 1.0
    loc: float = 1.0
    shape: float = 1.0


@dataclass(frozen=True)
class LossBreakdown:
    """The total loss (with gradient) and its detached terms."""

    total: torch.Tensor
    cls1: torch.Tensor
    cls2: torch.Tensor
    cls3: torch.Tensor
    loc_l1: torch.Tensor
    loc_iou: torch.Tensor
    shape: torch.Tensor
    distill: torch.Tensor | None = None  # the teacher term, when a teacher is configured

    def scalars(self) -> dict[str, float]:
        """Every term as a Python float, keyed by name."""
        out = {
            "loss": float(self.total.detach()),
            "cls1": float(self.cls1),
            "cls2": float(self.cls2),
            "cls3": float(self.cls3),
            "loc_l1": float(self.loc_l1),
            "loc_iou": float(self.loc_iou),
            "shape": float(self.shape),
        }
        if self.distill is not None:
            out["distill"] = float(self.distill)
        return out


def _flat_logits(logits: torch.Tensor) -> torch.Tensor:
    """``(B, 2, S, S)`` to ``(B, S*S, 2)``."""
    return logits.flatten(2).transpose(1, 2)


def balanced_cross_entropy(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """``0.5*mean NLL(positives) + 0.5*mean NLL(negatives)``; a side without cells adds 0.

    ``logits`` ``(B, 2, S, S)`` (channel 1 foreground), ``labels`` ``(B, S*S)`` or
    ``(B, S, S)`` in {-1, 0, 1}.
    """
    logp = F.log_softmax(_flat_logits(logits).float(), dim=-1).reshape(-1, 2)
    lab = labels.reshape(-1)
    total = logits.new_zeros((), dtype=torch.float32)
    for cls in (1, 0):
        sel = lab == cls
        if bool(sel.any()):
            total = total + 0.5 * F.nll_loss(logp[sel], lab[sel])
    return total


def centerness_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """BCE-with-logits of cls3 ``(B, 1, S, S)`` against the soft label ``(B, S, S)``."""
    return F.binary_cross_entropy_with_logits(logits[:, 0].float(), target.float())


def loc_l1_loss(loc: torch.Tensor, targets: AnchorTargets) -> torch.Tensor:
    """``sum |loc - target| * weight`` over cells and channels, divided by the batch size."""
    pred = loc.flatten(2).transpose(1, 2).float()  # (B, N, 4)
    diff = (pred - targets.loc_target).abs().sum(dim=-1)
    return (diff * targets.loc_weight).sum() / loc.shape[0]


def iou_loss(loc: torch.Tensor, anchors: torch.Tensor, targets: AnchorTargets) -> torch.Tensor:
    """``-log IoU`` of boxes decoded from prediction and target, weighted, normalised."""
    weight = targets.loc_weight
    wsum = weight.sum()
    if float(wsum) <= 0:
        return loc.new_zeros((), dtype=torch.float32)
    pred = loc.flatten(2).transpose(1, 2).float()
    sel = weight > 0
    pred_box = center_to_corners(decode_loc(pred[sel], anchors[sel]))
    target_box = center_to_corners(decode_loc(targets.loc_target[sel], anchors[sel]))
    iou = box_iou_corners(pred_box, target_box).clamp(min=1e-6)
    return (-torch.log(iou) * weight[sel]).sum() / wsum


def apn_loss(shape_map: torch.Tensor, targets: StaticTargets) -> torch.Tensor:
    """L1 over the 4 channels of ``D`` inside the supervised region, per masked cell."""
    diff = (shape_map.float() - targets.shape_target).abs().sum(dim=1)
    count = targets.shape_weight.sum()
    if float(count) <= 0:
        return shape_map.new_zeros((), dtype=torch.float32)
    return (diff * targets.shape_weight).sum() / count


def siamapn_loss(
    outputs: HeadOutputsLike,
    static: StaticTargets,
    anchor: AnchorTargets,
    anchors_cxcywh_px: torch.Tensor,
    weights: LossWeights | None = None,
) -> LossBreakdown:
    """All terms from head outputs with attributes ``cls1, cls2, cls3, loc, shape``."""
    w = weights or LossWeights()
    cls1 = balanced_cross_entropy(outputs.cls1, anchor.cls1)
    cls2 = balanced_cross_entropy(outputs.cls2, static.cls2)
    cls3 = centerness_loss(outputs.cls3, static.cls3)
    l1 = loc_l1_loss(outputs.loc, anchor)
    iou = iou_loss(outputs.loc, anchors_cxcywh_px, anchor)
    shape = apn_loss(outputs.shape, static)
    total = (
        w.loc * (w.loc_l1 * l1 + w.loc_iou * iou)
        + w.cls * (w.cls1 * cls1 + w.cls2 * cls2 + w.cls3 * cls3)
        + w.shape * shape
    )
    return LossBreakdown(
        total,
        cls1.detach(),
        cls2.detach(),
        cls3.detach(),
        l1.detach(),
        iou.detach(),
        shape.detach(),
    )
