"""One-pass-evaluation metrics: success (IoU), precision (centre error), normalised precision.

Conventions of the OTB / UAV123 toolkits: success at threshold ``t`` counts frames with
IoU strictly greater than ``t`` over 21 thresholds 0, 0.05, ..., 1 and its AUC is the
mean of that curve; precision counts frames whose centre error is at most ``t`` pixels
(0..50) and is reported at 20 px; normalised precision divides the centre error per axis
by the ground-truth size (LaSOT) and is the mean of its curve over 0..0.5. Frames whose
ground truth is missing (NaN, zero size) are left out of every metric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "NORM_PRECISION_THRESHOLDS",
    "PRECISION_THRESHOLDS_PX",
    "SUCCESS_THRESHOLDS",
    "SequenceMetrics",
    "center_errors_px",
    "evaluate_sequence",
    "iou_xywh",
    "normalized_center_errors",
    "summarise",
]

SUCCESS_THRESHOLDS = np.linspace(0.0, 1.0, 21)
PRECISION_THRESHOLDS_PX = np.arange(0, 51, dtype=np.float64)
NORM_PRECISION_THRESHOLDS = np.linspace(0.0, 0.5, 51)


def iou_xywh(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """IoU per row of ``(N, 4)`` x, y, w, h boxes."""
    p, g = np.asarray(pred, dtype=np.float64), np.asarray(gt, dtype=np.float64)
    x1 = np.maximum(p[:, 0], g[:, 0])
    y1 = np.maximum(p[:, 1], g[:, 1])
    x2 = np.minimum(p[:, 0] + p[:, 2], g[:, 0] + g[:, 2])
    y2 = np.minimum(p[:, 1] + p[:, 3], g[:, 1] + g[:, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    union = np.clip(p[:, 2], 0, None) * np.clip(p[:, 3], 0, None) + g[:, 2] * g[:, 3] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, inter / union, 0.0)


def _centres(b: np.ndarray) -> np.ndarray:
    return b[:, :2] + b[:, 2:] / 2.0


def center_errors_px(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Euclidean distance between box centres, pixels."""
    return np.linalg.norm(
        _centres(np.asarray(pred, float)) - _centres(np.asarray(gt, float)), axis=1
    )


def normalized_center_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Centre error with each axis divided by the ground-truth width / height."""
    g = np.asarray(gt, float)
    d = (_centres(np.asarray(pred, float)) - _centres(g)) / g[:, 2:]
    return np.linalg.norm(d, axis=1)


@dataclass(frozen=True)
class SequenceMetrics:
    """Per-sequence results: curves, headline numbers and the per-frame values."""

    name: str
    frames: int
    success_curve: np.ndarray
    precision_curve: np.ndarray
    norm_precision_curve: np.ndarray
    ious: np.ndarray
    center_errors_px: np.ndarray

    @property
    def success_auc(self) -> float:
        """Area under the success curve (mean over the 21 thresholds)."""
        return float(self.success_curve.mean())

    @property
    def precision_20px(self) -> float:
        """Fraction of frames with centre error at most 20 px."""
        return float(self.precision_curve[20])

    @property
    def norm_precision(self) -> float:
        """Area under the normalised-precision curve over 0..0.5."""
        return float(self.norm_precision_curve.mean())

    @property
    def mean_iou(self) -> float:
        """Mean IoU over the evaluated frames."""
        return float(self.ious.mean()) if self.ious.size else 0.0


def _valid_gt(gt: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.isfinite(gt).all(axis=1) & (gt[:, 2] > 0) & (gt[:, 3] > 0)


def evaluate_sequence(name: str, pred_xywh: np.ndarray, gt_xywh: np.ndarray) -> SequenceMetrics:
    """Metrics of one sequence; ``pred`` and ``gt`` are ``(N, 4)`` x, y, w, h (frame 0 included)."""
    pred, gt = np.asarray(pred_xywh, float), np.asarray(gt_xywh, float)
    if pred.shape != gt.shape or pred.ndim != 2 or pred.shape[1] != 4:
        raise ValueError(f"{name}: prediction {pred.shape} and ground truth {gt.shape} differ")
    keep = _valid_gt(gt)
    pred = np.where(np.isfinite(pred), pred, 0.0)[keep]
    gt = gt[keep]
    ious = iou_xywh(pred, gt)
    err = center_errors_px(pred, gt)
    nerr = normalized_center_errors(pred, gt)
    n = max(len(ious), 1)
    return SequenceMetrics(
        name=name,
        frames=int(keep.sum()),
        success_curve=np.array([(ious > t).sum() / n for t in SUCCESS_THRESHOLDS]),
        precision_curve=np.array([(err <= t).sum() / n for t in PRECISION_THRESHOLDS_PX]),
        norm_precision_curve=np.array([(nerr <= t).sum() / n for t in NORM_PRECISION_THRESHOLDS]),
        ious=ious,
        center_errors_px=err,
    )


def summarise(sequences: list[SequenceMetrics]) -> SequenceMetrics:
    """Overall metrics: curves averaged over sequences (each sequence weighs the same)."""
    if not sequences:
        raise ValueError("no sequences to summarise")
    return SequenceMetrics(
        name="overall",
        frames=sum(s.frames for s in sequences),
        success_curve=np.mean([s.success_curve for s in sequences], axis=0),
        precision_curve=np.mean([s.precision_curve for s in sequences], axis=0),
        norm_precision_curve=np.mean([s.norm_precision_curve for s in sequences], axis=0),
        ious=np.concatenate([s.ious for s in sequences]),
        center_errors_px=np.concatenate([s.center_errors_px for s in sequences]),
    )
