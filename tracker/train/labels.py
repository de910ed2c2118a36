"""Training labels of SiamAPN, vectorised over the batch (spec section 7).

Two kinds of label:

- *static* ones depend only on the ground-truth box in the search patch: the APN
  distance target and its supervised region, cls2 (inside the quarter-shrunk box)
  and cls3 (centre-ness);
- *anchor* ones depend on the APN's current anchors (from a detached ``D``): cls1
  (anchor quality by IoU) and the regression targets and weights.

Label values: 1 positive, 0 negative, -1 ignored. All random choices draw from the
``torch.Generator`` passed in, so a seeded run is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch

from tracker.train.geometry import AnchorGrid, box_iou_corners, center_to_corners

__all__ = [
    "AnchorLabelConfig",
    "AnchorTargets",
    "StaticTargets",
    "anchor_targets",
    "cell_index",
    "sample_from_mask",
    "static_targets",
]


@dataclass(frozen=True)
class AnchorLabelConfig:
    """Thresholds and sample counts of the official label code."""

    cls1_pos_iou: float = 0.80
    cls1_neg_iou: float = 0.50
    cls1_max_pos: int = 16
    cls1_max_neg: int = 48
    loc_pos_iou: float = 0.72
    loc_max_pos: int = 16
    cls2_max_neg: int = 48
    negative_prob: float = 0.05
    # "official": the sampler's negative pairs keep their positive cls2/cls3/APN labels and
    # cls1 draws its own independent coin (the official code). "linked": a negative pair
    # (template of another target) gets negatives only and no APN or loc supervision.
    negative_labels: Literal["official", "linked"] = "official"
    negative_block_cells: int = 7
    negative_count: int = 16
    centerness_ring_weight: float = 0.2


@dataclass(frozen=True)
class StaticTargets:
    """Labels that depend only on the ground-truth box; maps shaped ``(B, size, size)``."""

    shape_target: torch.Tensor  # (B, 4, S, S) distances l, r, t, b divided by scale
    shape_weight: torch.Tensor  # (B, S, S) 1 in the supervised region, else 0
    cls2: torch.Tensor  # (B, S, S) long in {-1, 0, 1}
    cls3: torch.Tensor  # (B, S, S) float soft centre-ness label


@dataclass(frozen=True)
class AnchorTargets:
    """Labels from the APN's anchors; flat over cells ``(B, size*size)``."""

    cls1: torch.Tensor  # (B, N) long in {-1, 0, 1}
    loc_target: torch.Tensor  # (B, N, 4) dx, dy, dw, dh
    loc_weight: torch.Tensor  # (B, N) 1/num_pos on sampled positives, else 0


def cell_index(coord_px: torch.Tensor, grid: AnchorGrid) -> torch.Tensor:
    """The official cell index of a patch coordinate: ``int((u - offset) / stride)``."""
    return torch.trunc((coord_px - grid.offset_px) / grid.stride_px).long()


def sample_from_mask(mask: torch.Tensor, k: int, generator: torch.Generator) -> torch.Tensor:
    """Keep at most ``k`` randomly chosen ``True`` entries per row of a ``(B, N)`` mask."""
    keys = torch.rand(mask.shape, generator=generator, device=mask.device)
    keys = torch.where(mask, keys, torch.full_like(keys, 2.0))
    order = keys.argsort(dim=1)
    ranks = torch.empty_like(order)
    ranks.scatter_(1, order, torch.arange(mask.shape[1], device=mask.device).expand_as(order))
    return mask & (ranks < k)


def _range_mask(lo: torch.Tensor, hi: torch.Tensor, size: int) -> torch.Tensor:
    """``(B, size)`` mask of indices ``lo <= k <= hi`` (inclusive, per sample)."""
    k = torch.arange(size, device=lo.device)
    return (k[None, :] >= lo[:, None]) & (k[None, :] <= hi[:, None])


def static_targets(
    gt_corners_px: torch.Tensor,
    grid: AnchorGrid,
    generator: torch.Generator,
    config: AnchorLabelConfig | None = None,
    negative_pairs: torch.Tensor | None = None,
) -> StaticTargets:
    """APN target and region, cls2 and cls3 for ground-truth boxes ``(B, 4)`` x1,y1,x2,y2.

    ``negative_pairs`` ``(B,)`` marks pairs whose template shows another target; it only
    matters with ``negative_labels="linked"``.
    """
    cfg = config or AnchorLabelConfig()
    gt = gt_corners_px.float()
    batch, size = gt.shape[0], grid.size
    x1, y1, x2, y2 = gt.unbind(-1)
    px, py = grid.cell_centres(gt.device)
    scale = grid.scale_px
    shape_target = (
        torch.stack(
            [
                px[None] - x1[:, None, None],
                x2[:, None, None] - px[None],
                py[None] - y1[:, None, None],
                y2[:, None, None] - py[None],
            ],
            dim=1,
        )
        / scale
    )

    idx = cell_index(gt, grid)  # (B, 4) unclipped ix1, iy1, ix2, iy2
    ix1, iy1, ix2, iy2 = idx.unbind(-1)
    wc, hc = ix2 - ix1, iy2 - iy1
    cols = _range_mask(ix1 - wc // 3, ix2 + wc // 3, size)
    rows = _range_mask(iy1 - hc // 3, iy2 + hc // 3, size)
    shape_weight = (rows[:, :, None] & cols[:, None, :]).float()

    cidx = idx.clamp(0, size - 1)
    cx1, cy1, cx2, cy2 = cidx.unbind(-1)
    cwc, chc = cx2 - cx1, cy2 - cy1
    box_cols = _range_mask(cx1, cx2, size)
    box_rows = _range_mask(cy1, cy2, size)
    in_box = box_rows[:, :, None] & box_cols[:, None, :]
    core_cols = _range_mask(cx1 + cwc // 4, cx2 - cwc // 4, size)
    core_rows = _range_mask(cy1 + chc // 4, cy2 - chc // 4, size)
    in_core = core_rows[:, :, None] & core_cols[:, None, :]

    outside = (~in_box).reshape(batch, -1)
    negatives = sample_from_mask(outside, cfg.cls2_max_neg, generator).reshape(batch, size, size)
    cls2 = torch.full((batch, size, size), -1, dtype=torch.long, device=gt.device)
    cls2[negatives] = 0
    cls2[in_core] = 1

    k = torch.arange(size, device=gt.device)
    col_ratio = _centre_ratio(k[None, :] - cx1[:, None], cx2[:, None] - k[None, :])
    row_ratio = _centre_ratio(k[None, :] - cy1[:, None], cy2[:, None] - k[None, :])
    centreness = torch.sqrt((row_ratio[:, :, None] * col_ratio[:, None, :]).clamp(min=0))
    weight = torch.where(in_core, 1.0, cfg.centerness_ring_weight)
    cls3 = torch.where(in_box, weight * centreness, torch.zeros_like(centreness))
    if cfg.negative_labels == "linked" and negative_pairs is not None:
        neg = negative_pairs.to(gt.device).bool()
        anywhere = sample_from_mask(
            torch.ones(batch, size * size, dtype=torch.bool, device=gt.device),
            cfg.cls2_max_neg,
            generator,
        ).reshape(batch, size, size)
        cls2 = torch.where(neg[:, None, None], torch.where(anywhere, 0, -1), cls2)
        cls3 = torch.where(neg[:, None, None], torch.zeros_like(cls3), cls3)
        shape_weight = torch.where(neg[:, None, None], torch.zeros_like(shape_weight), shape_weight)
    return StaticTargets(shape_target, shape_weight, cls2, cls3)


def _centre_ratio(near: torch.Tensor, far: torch.Tensor) -> torch.Tensor:
    """``min(a, b) / max(a, b)`` of the distances to both box edges; 1 for a one-cell box."""
    near_f, far_f = near.float(), far.float()
    hi = torch.maximum(near_f, far_f)
    lo = torch.minimum(near_f, far_f)
    return torch.where(hi > 0, lo / hi.clamp(min=1e-9), torch.ones_like(hi))


def anchor_targets(
    anchors_cxcywh_px: torch.Tensor,
    gt_corners_px: torch.Tensor,
    grid: AnchorGrid,
    generator: torch.Generator,
    config: AnchorLabelConfig | None = None,
    negative_pairs: torch.Tensor | None = None,
) -> AnchorTargets:
    """cls1 labels and regression targets from the APN's anchors ``(B, N, 4)`` cx,cy,w,h.

    With ``negative_labels="linked"`` the sampler's ``negative_pairs`` ``(B,)`` replace the
    labeller's own coin.
    """
    cfg = config or AnchorLabelConfig()
    anchors = anchors_cxcywh_px.float()
    gt = gt_corners_px.float()
    batch, n = anchors.shape[0], anchors.shape[1]
    iou = box_iou_corners(center_to_corners(anchors), gt[:, None, :])

    positives = sample_from_mask(iou > cfg.cls1_pos_iou, cfg.cls1_max_pos, generator)
    negatives = sample_from_mask(iou <= cfg.cls1_neg_iou, cfg.cls1_max_neg, generator)
    cls1 = torch.full((batch, n), -1, dtype=torch.long, device=anchors.device)
    cls1[negatives] = 0
    cls1[positives] = 1

    # The labeller's own negative coin: 16 random cells around the centre become negatives.
    coin = torch.rand(batch, generator=generator, device=anchors.device) < cfg.negative_prob
    if cfg.negative_labels == "linked":
        coin = (
            negative_pairs.to(anchors.device).bool()
            if negative_pairs is not None
            else torch.zeros_like(coin)
        )
    centre = cell_index((gt[:, :2] + gt[:, 2:]) / 2, grid).clamp(0, grid.size - 1)
    half = cfg.negative_block_cells // 2
    block_cols = _range_mask(centre[:, 0] - half, centre[:, 0] + half, grid.size)
    block_rows = _range_mask(centre[:, 1] - half, centre[:, 1] + half, grid.size)
    block = (block_rows[:, :, None] & block_cols[:, None, :]).reshape(batch, -1)
    block_neg = sample_from_mask(block, cfg.negative_count, generator)
    neg_labels = torch.where(block_neg, 0, -1)
    cls1 = torch.where(coin[:, None], neg_labels, cls1)

    gcx, gcy = (gt[:, 0] + gt[:, 2]) / 2, (gt[:, 1] + gt[:, 3]) / 2
    gw, gh = gt[:, 2] - gt[:, 0], gt[:, 3] - gt[:, 1]
    acx, acy, aw, ah = anchors.unbind(-1)
    eps = 1e-6
    aw_s, ah_s = aw.clamp(min=eps), ah.clamp(min=eps)
    loc_target = torch.stack(
        [
            (gcx[:, None] - acx) / aw_s,
            (gcy[:, None] - acy) / ah_s,
            torch.log(gw[:, None].clamp(min=eps) / aw_s),
            torch.log(gh[:, None].clamp(min=eps) / ah_s),
        ],
        dim=-1,
    )
    loc_pos = sample_from_mask(iou > cfg.loc_pos_iou, cfg.loc_max_pos, generator)
    degenerate = ((aw <= 0) | (ah <= 0)).any(dim=1)
    loc_pos = loc_pos & ~(degenerate | coin)[:, None]
    count = loc_pos.sum(dim=1, keepdim=True).clamp(min=1).float()
    loc_weight = loc_pos.float() / count
    return AnchorTargets(cls1, loc_target, loc_weight)
