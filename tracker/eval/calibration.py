"""Calibrate the lost threshold: how a tracker's score separates on-target frames from
frames where it is off target or the target is hidden.

A frame is *on target* when the prediction overlaps the ground truth with IoU at least
``on_iou``; *off target* when the IoU is at most ``off_iou`` or the target is absent (no
valid ground-truth box). Frames in between are ambiguous and not used. The suggested
threshold maximises balanced accuracy (the mean of the two classes' hit rates): a frame
is called lost when its score is strictly below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tracker.eval.metrics import _valid_gt, iou_xywh

__all__ = ["ScoreCalibration", "calibrate_lost_score", "frame_ious"]


@dataclass(frozen=True)
class ScoreCalibration:
    """Score quantiles per class and the threshold that separates them best."""

    on_target_frames: int
    off_target_frames: int
    on_p05: float
    on_p50: float
    off_p50: float
    off_p95: float
    threshold: float
    balanced_accuracy: float


def frame_ious(pred_xywh: np.ndarray, gt_xywh: np.ndarray) -> np.ndarray:
    """IoU per frame; NaN where the ground truth has no valid box (target absent)."""
    pred, gt = np.asarray(pred_xywh, float), np.asarray(gt_xywh, float)
    valid = _valid_gt(gt)
    out = np.full(len(gt), np.nan)
    if valid.any():
        p = np.where(np.isfinite(pred[valid]), pred[valid], 0.0)
        out[valid] = iou_xywh(p, gt[valid])
    return out


def _quantile(values: np.ndarray, q: float) -> float:
    return float(np.quantile(values, q)) if values.size else math.nan


def calibrate_lost_score(
    scores: np.ndarray, ious: np.ndarray, on_iou: float = 0.5, off_iou: float = 0.1
) -> ScoreCalibration:
    """The score statistics of ``scores`` against per-frame ``ious`` (NaN: target absent)."""
    s, iou = np.asarray(scores, float), np.asarray(ious, float)
    if s.shape != iou.shape:
        raise ValueError(f"scores {s.shape} and IoUs {iou.shape} differ")
    finite = np.isfinite(s)
    on = s[finite & (iou >= on_iou)]
    off = s[finite & (np.isnan(iou) | (iou <= off_iou))]
    best_t, best_acc = math.nan, math.nan
    if on.size and off.size:
        candidates = np.unique(np.concatenate([on, off]))
        # A threshold t calls lost when score < t: off frames below t are caught, on
        # frames at or above t are kept.
        on_sorted, off_sorted = np.sort(on), np.sort(off)
        kept = 1.0 - np.searchsorted(on_sorted, candidates, side="left") / on.size
        caught = np.searchsorted(off_sorted, candidates, side="left") / off.size
        acc = (kept + caught) / 2.0
        i = int(np.argmax(acc))
        best_t, best_acc = float(candidates[i]), float(acc[i])
    return ScoreCalibration(
        on_target_frames=int(on.size),
        off_target_frames=int(off.size),
        on_p05=_quantile(on, 0.05),
        on_p50=_quantile(on, 0.5),
        off_p50=_quantile(off, 0.5),
        off_p95=_quantile(off, 0.95),
        threshold=best_t,
        balanced_accuracy=best_acc,
    )
