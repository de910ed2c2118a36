"""Label assignment against hand-computed small cases (spec section 7)."""

from __future__ import annotations

import math

import torch

from tracker.train.geometry import AnchorGrid, anchors_from_shape_map
from tracker.train.labels import (
    AnchorLabelConfig,
    anchor_targets,
    cell_index,
    sample_from_mask,
    static_targets,
)

GRID = AnchorGrid()


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def test_cell_index_truncates_towards_zero() -> None:
    coords = torch.tensor([60.0, 63.0, 70.9, 71.0, 50.0, 230.0])
    # (60-63)/8 = -0.375 -> 0 (truncation, not floor); (50-63)/8 = -1.6 -> -1; (230-63)/8 -> 20
    assert cell_index(coords, GRID).tolist() == [0, 0, 0, 1, -1, 20]


def test_anchor_from_shape_map_cell_layout() -> None:
    d = torch.zeros(1, 4, 21, 21)
    d[0, :, 0, 0] = torch.tensor([10.0, 30.0, 20.0, 20.0]) / 143
    d[0, :, 10, 10] = torch.tensor([5.0, 5.0, 8.0, 2.0]) / 143
    anchors = anchors_from_shape_map(d, GRID)
    assert anchors.shape == (1, 441, 4)
    # cell (0, 0) sits at (63, 63); centre moves by (r - l)/2 = 10 px right.
    assert torch.allclose(anchors[0, 0], torch.tensor([73.0, 63.0, 40.0, 40.0]))
    # cell (10, 10) is the patch centre 143; (b - t)/2 = -3 px.
    assert torch.allclose(anchors[0, 10 * 21 + 10], torch.tensor([143.0, 140.0, 10.0, 10.0]))


def test_apn_target_and_supervised_region() -> None:
    gt = torch.tensor([[119.0, 119.0, 167.0, 167.0]])  # cells 7..13 on both axes
    t = static_targets(gt, GRID, _gen())
    # Cell (0, 0) is at pixel (63, 63).
    expected = torch.tensor([63 - 119, 167 - 63, 63 - 119, 167 - 63]) / 143.0
    assert torch.allclose(t.shape_target[0, :, 0, 0], expected)
    # Cell (10, 12) is at (159, 143).
    expected = torch.tensor([159 - 119, 167 - 159, 143 - 119, 167 - 143]) / 143.0
    assert torch.allclose(t.shape_target[0, :, 10, 12], expected)
    # Region: cells 7..13 expanded by 6 // 3 = 2 on each side -> 5..15, an 11 x 11 block.
    w = t.shape_weight[0]
    assert w.sum() == 121
    assert w[5:16, 5:16].all() and w[4].sum() == 0 and w[:, 16].sum() == 0


def test_region_uses_unclipped_indices() -> None:
    # x1 = 23 -> cell (23-63)/8 = -5; x2 = 103 -> 5; extent 10 -> expand 3: cols -8..8 -> 0..8.
    gt = torch.tensor([[23.0, 119.0, 103.0, 167.0]])
    w = static_targets(gt, GRID, _gen()).shape_weight[0]
    assert w[10, :9].all() and w[10, 9:].sum() == 0


def test_cls2_core_ring_and_sampled_negatives() -> None:
    gt = torch.tensor([[119.0, 119.0, 167.0, 167.0]])  # cell box 7..13, core 8..12
    cls2 = static_targets(gt, GRID, _gen()).cls2[0]
    assert (cls2[8:13, 8:13] == 1).all()
    assert (cls2 == 1).sum() == 25
    ring = torch.zeros(21, 21, dtype=torch.bool)
    ring[7:14, 7:14] = True
    ring[8:13, 8:13] = False
    assert (cls2[ring] == -1).all()
    outside = torch.ones(21, 21, dtype=torch.bool)
    outside[7:14, 7:14] = False
    assert (cls2[outside] == 0).sum() == 48
    assert ((cls2[outside] == 0) | (cls2[outside] == -1)).all()


def test_cls3_centreness_values() -> None:
    # Columns 0..20 (extent 20, core 5..15), rows 7..13 (extent 6, core 8..12).
    gt = torch.tensor([[63.0, 119.0, 223.0, 167.0]])
    cls3 = static_targets(gt, GRID, _gen()).cls3[0]
    assert math.isclose(float(cls3[10, 10]), 1.0, rel_tol=1e-6)
    # Core cell (10, 6): column ratio min(6, 14) / 14.
    assert math.isclose(float(cls3[10, 6]), math.sqrt(6 / 14), rel_tol=1e-6)
    # Ring cell (10, 3): 0.2 * sqrt(3 / 17).
    assert math.isclose(float(cls3[10, 3]), 0.2 * math.sqrt(3 / 17), rel_tol=1e-6)
    # Core cell (9, 10): row ratio min(2, 4) / 4.
    assert math.isclose(float(cls3[9, 10]), math.sqrt(0.5), rel_tol=1e-6)
    # Box edges and outside are 0.
    assert float(cls3[7, 10]) == 0.0 and float(cls3[5, 10]) == 0.0


def _anchor_case() -> tuple[torch.Tensor, torch.Tensor]:
    gt = torch.tensor([[123.0, 123.0, 163.0, 163.0]])  # 40 x 40 at the centre
    anchors = torch.tensor([20.0, 20.0, 10.0, 10.0]).repeat(1, 441, 1)  # IoU 0
    anchors[0, 0] = torch.tensor([143.0, 143.0, 40.0, 40.0])  # IoU 1
    anchors[0, 1] = torch.tensor([143.0, 143.0, 30.0, 40.0])  # IoU 0.75
    anchors[0, 2] = torch.tensor([143.0, 143.0, 24.0, 40.0])  # IoU 0.6
    return anchors, gt


def test_cls1_and_loc_from_anchor_iou() -> None:
    anchors, gt = _anchor_case()
    cfg = AnchorLabelConfig(negative_prob=0.0)
    t = anchor_targets(anchors, gt, GRID, _gen(), cfg)
    assert t.cls1[0, 0] == 1 and t.cls1[0, 1] == -1 and t.cls1[0, 2] == -1
    assert (t.cls1[0] == 1).sum() == 1 and (t.cls1[0] == 0).sum() == 48
    # loc: IoU > 0.72 -> cells 0 and 1, weight 1/2 each.
    assert torch.allclose(t.loc_weight[0, :3], torch.tensor([0.5, 0.5, 0.0]))
    assert t.loc_weight[0].sum() == 1.0
    assert torch.allclose(t.loc_target[0, 0], torch.zeros(4), atol=1e-6)
    assert torch.allclose(
        t.loc_target[0, 1], torch.tensor([0.0, 0.0, math.log(40 / 30), 0.0]), atol=1e-6
    )


def test_cls1_positive_and_loc_sampling_caps() -> None:
    gt = torch.tensor([[123.0, 123.0, 163.0, 163.0]])
    anchors = torch.tensor([143.0, 143.0, 40.0, 40.0]).repeat(1, 441, 1)
    t = anchor_targets(anchors, gt, GRID, _gen(), AnchorLabelConfig(negative_prob=0.0))
    assert (t.cls1 == 1).sum() == 16 and (t.cls1 == 0).sum() == 0
    assert (t.loc_weight > 0).sum() == 16
    assert torch.allclose(t.loc_weight.sum(), torch.tensor(1.0))


def test_negative_coin_marks_block_around_centre() -> None:
    anchors, gt = _anchor_case()
    t = anchor_targets(anchors, gt, GRID, _gen(), AnchorLabelConfig(negative_prob=1.0))
    cls1 = t.cls1[0].reshape(21, 21)
    assert (cls1 == 0).sum() == 16 and (cls1 == 1).sum() == 0
    assert (cls1[7:14, 7:14] == 0).sum() == 16  # centre cell 10 +- 3
    assert t.loc_weight.sum() == 0


def test_degenerate_anchor_drops_loc_for_the_sample() -> None:
    anchors, gt = _anchor_case()
    anchors[0, 100, 2] = -1.0
    t = anchor_targets(anchors, gt, GRID, _gen(), AnchorLabelConfig(negative_prob=0.0))
    assert t.loc_weight.sum() == 0
    assert t.cls1[0, 0] == 1


def test_sample_from_mask_is_seeded_and_capped() -> None:
    mask = torch.rand(3, 100, generator=_gen(1)) > 0.3
    a = sample_from_mask(mask, 10, _gen(5))
    b = sample_from_mask(mask, 10, _gen(5))
    assert torch.equal(a, b)
    assert (a.sum(1) == 10).all() and not (a & ~mask).any()


def test_training_anchors_match_the_inference_anchors() -> None:
    from tracker.anchors import anchors_from_shape

    d = torch.randn(2, 4, 21, 21, generator=_gen(3)) * 0.2
    ours = anchors_from_shape_map(d, GRID).numpy()
    theirs = anchors_from_shape(d.numpy(), relative=False)
    assert ours.shape == theirs.shape == (2, 441, 4)
    assert abs(ours - theirs).max() < 1e-3


def test_linked_negative_pairs_get_only_negatives() -> None:
    anchors, gt = _anchor_case()
    gt2 = gt.repeat(2, 1)
    anchors2 = anchors.repeat(2, 1, 1)
    neg = torch.tensor([True, False])
    cfg = AnchorLabelConfig(negative_labels="linked", negative_prob=1.0)  # coin unused
    s = static_targets(gt2, GRID, _gen(), cfg, neg)
    a = anchor_targets(anchors2, gt2, GRID, _gen(), cfg, neg)
    assert (s.cls2[0] == 1).sum() == 0 and (s.cls2[0] == 0).sum() == 48
    assert s.cls3[0].sum() == 0 and s.shape_weight[0].sum() == 0
    assert (a.cls1[0] == 0).sum() == 16 and a.loc_weight[0].sum() == 0
    # The positive pair keeps its labels: no labeller coin in linked mode.
    assert (s.cls2[1] == 1).sum() > 0 and a.cls1[1, 0] == 1 and a.loc_weight[1].sum() == 1
    # Official mode ignores the sampler's flag for cls2.
    off = static_targets(gt2, GRID, _gen(), AnchorLabelConfig(), neg)
    assert (off.cls2[0] == 1).sum() > 0
