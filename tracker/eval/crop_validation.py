"""Validation on crop511 sequences: localisation and the score's on/off-target separation.

A crop511 sequence is not a video a tracker can run through (every crop is centred on
the target), so each validation pair is one tracker step: ``init`` on the sequence's
first crop with its box, then ``update`` on a later crop moved by a deterministic shift
(up to ``shift_px`` each way, as training's search shift), so the target is not where
the tracker last saw it. Each positive pair gives a box (IoU with the truth) and a
score; each negative pair, the same template against a shifted crop of *another*
validation sequence, gives a score where no target is in view.

Off-target frames are the positives whose IoU is at most 0.1 plus every negative; on-
target frames are the positives with IoU at least 0.5. The balanced accuracy of
``score >= lost_score`` over those two sets says how well the lost logic can tell them
apart; ``best_threshold`` is the threshold that maximises it (a calibration).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import cv2
import numpy as np

from tracker.eval.metrics import iou_xywh
from tracker.train.datasets import VideoSequence

__all__ = ["CropValidation", "balanced_accuracy", "validate_crops"]

ON_TARGET_IOU = 0.5
OFF_TARGET_IOU = 0.1


@dataclass(frozen=True)
class CropValidation:
    """The per-pair results of one validation run."""

    ious: np.ndarray  # (P,) positives
    positive_scores: np.ndarray  # (P,)
    negative_scores: np.ndarray  # (N,)

    @property
    def success_auc(self) -> float:
        """Mean over IoU thresholds 0, 0.05, ..., 1 of the share of positives above it."""
        thresholds = np.linspace(0.0, 1.0, 21)
        return float(np.mean([(self.ious > t).mean() for t in thresholds]))

    @property
    def on_target_scores(self) -> np.ndarray:
        """Scores of positives with IoU >= 0.5."""
        return self.positive_scores[self.ious >= ON_TARGET_IOU]

    @property
    def off_target_scores(self) -> np.ndarray:
        """Scores of positives with IoU <= 0.1 and of every negative."""
        drifted = self.positive_scores[self.ious <= OFF_TARGET_IOU]
        return np.concatenate([drifted, self.negative_scores])

    def separation(self, threshold: float) -> float:
        """Balanced accuracy of ``score >= threshold`` as on-target."""
        return balanced_accuracy(self.on_target_scores, self.off_target_scores, threshold)

    def best_threshold(self) -> tuple[float, float]:
        """(threshold, balanced accuracy) maximising the separation over the seen scores."""
        candidates = np.unique(np.concatenate([self.on_target_scores, self.off_target_scores]))
        best = (float("nan"), 0.0)
        for t in candidates:
            acc = self.separation(float(t))
            if acc > best[1]:
                best = (float(t), acc)
        return best

    def summary(self, lost_score: float) -> dict[str, object]:
        """The headline figures (JSON-ready)."""
        threshold, best = self.best_threshold()
        drifted = int((self.ious <= OFF_TARGET_IOU).sum())
        return {
            "pairs_positive": int(self.ious.size),
            "pairs_negative": int(self.negative_scores.size),
            "success_auc": round(self.success_auc, 4),
            "on_target_frames": int(self.on_target_scores.size),
            "off_target_frames_drifted": drifted,
            "off_target_frames_no_target": int(self.negative_scores.size),
            "lost_score": lost_score,
            "balanced_accuracy_at_lost_score": round(self.separation(lost_score), 4),
            "best_threshold": round(threshold, 4),
            "balanced_accuracy_at_best": round(best, 4),
        }


def balanced_accuracy(on: np.ndarray, off: np.ndarray, threshold: float) -> float:
    """Mean of the on-target hit rate and the off-target rejection rate."""
    if on.size == 0 or off.size == 0:
        return float("nan")
    return 0.5 * (float((on >= threshold).mean()) + float((off < threshold).mean()))


def _read(path: object) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise OSError(f"{path}: cannot read image")
    return np.asarray(image)


def _shifted(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """The image translated by (dx, dy) px, padded with its mean colour."""
    m = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    mean = tuple(float(v) for v in image.reshape(-1, 3).mean(axis=0))
    h, w = image.shape[:2]
    return cv2.warpAffine(image, m, (w, h), borderMode=cv2.BORDER_CONSTANT, borderValue=mean)


class _StepTracker(Protocol):
    def init(self, frame_bgr: np.ndarray, box_xywh: Sequence[float]) -> None: ...

    def update(self, frame_bgr: np.ndarray) -> Any: ...


def validate_crops(
    make_tracker: Callable[[], _StepTracker],
    sequences: Sequence[VideoSequence],
    frame_step: int = 2,
    shift_px: float = 48.0,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> CropValidation:
    """Run the positive and negative pairs of ``sequences`` (see the module docstring).

    ``make_tracker()`` returns a fresh tracker with ``init(frame, box)`` and
    ``update(frame) -> result`` (``box_xywh``, ``score``). Every ``frame_step``-th crop
    after the first is a search; negatives take the crop at the same position of the
    next sequence in the list.
    """
    if len(sequences) < 2:
        raise ValueError("crop validation needs at least two sequences (for negatives)")
    rng = np.random.default_rng(seed)
    ious: list[float] = []
    pos: list[float] = []
    neg: list[float] = []
    jobs = [
        (k, i) for k, seq in enumerate(sequences) for i in range(frame_step, len(seq), frame_step)
    ]
    for done, (k, i) in enumerate(jobs):
        seq = sequences[k]
        other = sequences[(k + 1) % len(sequences)]
        template = _read(seq.frame_paths[0])
        search = _read(seq.frame_paths[i])
        distractor = _read(other.frame_paths[i % len(other)])
        dx, dy = (float(v) for v in rng.uniform(-shift_px, shift_px, 2))
        truth = seq.boxes_xywh_px[i] + np.array([dx, dy, 0.0, 0.0])
        for image, is_positive in ((search, True), (distractor, False)):
            tracker = make_tracker()
            tracker.init(template, [float(v) for v in seq.boxes_xywh_px[0]])
            result = tracker.update(_shifted(image, dx, dy))
            score = float(result.score)
            if is_positive:
                box = np.asarray(result.box_xywh, dtype=float)[None]
                ious.append(float(iou_xywh(box, truth[None])[0]))
                pos.append(score)
            else:
                neg.append(score)
        if progress is not None:
            progress(done + 1, len(jobs))
    return CropValidation(np.array(ious), np.array(pos), np.array(neg))
