"""From head outputs to the next target state (spec section 6, steps 3-10)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker.anchors import anchors_from_shape, decode_boxes
from tracker.config import TrackerConfig

__all__ = ["StepDecision", "combined_scores", "decide_step", "hanning_window", "penalties"]


@dataclass(frozen=True)
class StepDecision:
    """Outcome of one tracking step in frame pixels (centre and size), before clipping."""

    centre_xy: tuple[float, float]
    size_wh: tuple[float, float]
    score: float
    best_index: int


def hanning_window(size: int) -> np.ndarray:
    """Flat (size*size,) outer product of two ``np.hanning`` vectors, row-major."""
    h = np.hanning(size)
    return np.outer(h, h).reshape(-1)


def _foreground(logits: np.ndarray) -> np.ndarray:
    """Softmax foreground probability of a (2, S, S) logit map, flat."""
    two = np.asarray(logits, dtype=np.float64).reshape(2, -1)
    return 1.0 / (1.0 + np.exp(two[0] - two[1]))


def combined_scores(
    cls1: np.ndarray, cls2: np.ndarray, cls3: np.ndarray, config: TrackerConfig
) -> np.ndarray:
    """Flat ``(w1*p1 + w2*p2 + w3*q3) / 3``; ``q3`` is the raw logit unless configured."""
    w1, w2, w3 = config.score_weights
    q3 = np.asarray(cls3, dtype=np.float64).reshape(-1)
    if not config.cls3_raw_logit:
        q3 = 1.0 / (1.0 + np.exp(-q3))
    return (w1 * _foreground(cls1) + w2 * _foreground(cls2) + w3 * q3) / 3.0


def _change(r: np.ndarray) -> np.ndarray:
    return np.maximum(r, 1.0 / (r + 1e-5))


def _pad_size(w: np.ndarray | float, h: np.ndarray | float) -> np.ndarray:
    pad = (np.asarray(w) + np.asarray(h)) * 0.5
    return np.sqrt((w + pad) * (h + pad))


def penalties(
    boxes: np.ndarray, size_wh: tuple[float, float], scale_z: float, penalty_k: float
) -> np.ndarray:
    """Scale and aspect-change penalty per box (boxes in patch px, size in frame px)."""
    w, h = size_wh
    pw, ph = boxes[:, 2], boxes[:, 3]
    s_c = _change(_pad_size(pw, ph) / _pad_size(w * scale_z, h * scale_z))
    r_c = _change((w / (h + 1e-5)) / (pw / (ph + 1e-5)))
    return np.exp(-(r_c * s_c - 1.0) * penalty_k)


def decide_step(
    cls1: np.ndarray,
    cls2: np.ndarray,
    cls3: np.ndarray,
    loc: np.ndarray,
    shape: np.ndarray,
    centre_xy: tuple[float, float],
    size_wh: tuple[float, float],
    scale_z: float,
    config: TrackerConfig,
    window: np.ndarray,
) -> StepDecision:
    """Pick the best cell and return the smoothed new centre and size (frame pixels).

    Maps are for one sample: cls1/cls2 (2,S,S), cls3 (1,S,S), loc and shape (4,S,S).
    """
    anchors = anchors_from_shape(shape, stride=config.stride_px, scale=config.shape_scale_px)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        boxes = decode_boxes(loc, anchors)
        score = combined_scores(cls1, cls2, cls3, config)
        penalty = penalties(boxes, size_wh, scale_z, config.penalty_k)
    pscore = penalty * score * (1.0 - config.window_influence) + window * config.window_influence
    # Cells with degenerate anchors give NaN; they must never win the argmax.
    best = int(np.argmax(np.nan_to_num(pscore, nan=-np.inf)))
    bx, by, bw, bh = boxes[best] / scale_z
    lr = float(penalty[best] * score[best] * config.lr)
    w = size_wh[0] * (1.0 - lr) + bw * lr
    h = size_wh[1] * (1.0 - lr) + bh * lr
    return StepDecision(
        centre_xy=(centre_xy[0] + float(bx), centre_xy[1] + float(by)),
        size_wh=(float(w), float(h)),
        score=float(score[best]),
        best_index=best,
    )
