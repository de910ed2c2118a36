"""Loss terms against hand-computed small cases (spec section 8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from tracker.train.labels import AnchorTargets, StaticTargets
from tracker.train.losses import (
    LossWeights,
    apn_loss,
    balanced_cross_entropy,
    centerness_loss,
    iou_loss,
    loc_l1_loss,
    siamapn_loss,
)


def test_balanced_cross_entropy_hand_case() -> None:
    logits = torch.zeros(1, 2, 1, 3)
    logits[0, 1, 0, 0] = math.log(3.0)  # p_fg = 3/4
    logits[0, 0, 0, 2] = 50.0  # ignored cell: must not count
    labels = torch.tensor([[1, 0, -1]])
    expected = 0.5 * -math.log(0.75) + 0.5 * math.log(2.0)
    assert math.isclose(float(balanced_cross_entropy(logits, labels)), expected, rel_tol=1e-6)


def test_balanced_cross_entropy_without_positives_is_half_negative_term() -> None:
    logits = torch.zeros(1, 2, 1, 2)
    labels = torch.tensor([[0, -1]])
    assert math.isclose(
        float(balanced_cross_entropy(logits, labels)), 0.5 * math.log(2.0), rel_tol=1e-6
    )


def test_centerness_bce_hand_case() -> None:
    logits = torch.tensor([[[[0.0, 2.0]]]])
    target = torch.tensor([[[0.3, 1.0]]])
    s = 1 / (1 + math.exp(-2.0))
    expected = (math.log(2.0) - math.log(s)) / 2
    assert math.isclose(float(centerness_loss(logits, target)), expected, rel_tol=1e-6)


def _anchor_targets(n: int = 2) -> AnchorTargets:
    target = torch.zeros(2, n, 4)
    weight = torch.zeros(2, n)
    weight[0, 0] = 1.0
    return AnchorTargets(torch.full((2, n), -1), target, weight)


def test_loc_l1_divides_by_batch() -> None:
    t = _anchor_targets()
    loc = torch.zeros(2, 4, 1, 2)
    loc[0, :, 0, 0] = torch.tensor([1.0, -2.0, 0.0, 0.5])  # |.| sums to 3.5
    loc[1, :, 0, 1] = 9.0  # weight 0: ignored
    assert math.isclose(float(loc_l1_loss(loc, t)), 3.5 / 2, rel_tol=1e-6)


def test_iou_loss_hand_case() -> None:
    t = _anchor_targets()
    anchors = torch.tensor([143.0, 143.0, 40.0, 40.0]).repeat(2, 2, 1)
    loc = torch.zeros(2, 4, 1, 2)
    loc[0, 2, 0, 0] = math.log(0.5)  # width 20 inside the 40-wide target: IoU 1/2
    assert math.isclose(float(iou_loss(loc, anchors, t)), math.log(2.0), rel_tol=1e-5)


def test_apn_loss_per_masked_cell() -> None:
    target = torch.zeros(1, 4, 2, 2)
    weight = torch.tensor([[[1.0, 0.0], [1.0, 0.0]]])
    static = StaticTargets(target, weight, torch.zeros(1, 2, 2), torch.zeros(1, 2, 2))
    d = torch.zeros(1, 4, 2, 2)
    d[0, :, 0, 0] = torch.tensor([0.1, -0.1, 0.2, 0.0])  # 0.4
    d[0, :, 1, 0] = torch.tensor([0.0, 0.0, 0.0, 0.2])  # 0.2
    d[0, :, 0, 1] = 5.0  # outside the region
    assert math.isclose(float(apn_loss(d, static)), 0.6 / 2, rel_tol=1e-6)


@dataclass
class _Outputs:
    cls1: torch.Tensor
    cls2: torch.Tensor
    cls3: torch.Tensor
    loc: torch.Tensor
    shape: torch.Tensor


def test_total_weights_cls1_at_1_2() -> None:
    torch.manual_seed(0)
    outputs = _Outputs(
        torch.randn(2, 2, 1, 2),
        torch.randn(2, 2, 1, 2),
        torch.randn(2, 1, 1, 2),
        torch.randn(2, 4, 1, 2) * 0.1,
        torch.randn(2, 4, 1, 2),
    )
    static = StaticTargets(
        torch.zeros(2, 4, 1, 2),
        torch.ones(2, 1, 2),
        torch.tensor([[[1, 0]], [[0, -1]]]),
        torch.full((2, 1, 2), 0.5),
    )
    anchor = AnchorTargets(torch.tensor([[1, 0], [-1, 0]]), torch.zeros(2, 2, 4), torch.zeros(2, 2))
    anchor.loc_weight[0, 0] = 1.0
    anchors = torch.tensor([143.0, 143.0, 40.0, 40.0]).repeat(2, 2, 1)
    out = siamapn_loss(outputs, static, anchor, anchors)
    parts = out.scalars()
    expected = (
        1.2 * parts["cls1"]
        + parts["cls2"]
        + parts["cls3"]
        + parts["loc_l1"]
        + parts["loc_iou"]
        + parts["shape"]
    )
    assert math.isclose(parts["loss"], expected, rel_tol=1e-6)
    assert LossWeights().cls1 == 1.2 and LossWeights().cls2 == 1.0
