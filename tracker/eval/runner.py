"""Run a tracker through a sequence one pass (OPE) and time it."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from tracker.eval.calibration import frame_ious
from tracker.eval.metrics import SequenceMetrics, evaluate_sequence
from tracker.train.datasets import VideoSequence
from tracker.types import Tracker

__all__ = ["SequenceRun", "run_sequence", "start_index"]


@dataclass(frozen=True)
class SequenceRun:
    """Boxes of one tracker on one sequence, its metrics and its speed.

    ``ious`` is per frame (NaN where the target is absent); frame 0 is the initialisation.
    """

    tracker: str
    sequence: str
    boxes_xywh_px: np.ndarray
    scores: np.ndarray
    metrics: SequenceMetrics
    update_seconds: float
    updates: int
    ious: np.ndarray

    @property
    def fps(self) -> float:
        """Frames per second of ``update`` calls (image decoding excluded)."""
        return self.updates / self.update_seconds if self.update_seconds > 0 else float("nan")


MIN_START_SIDE_PX = 4.0
MIN_START_AREA_OF_MEDIAN = 0.25


def start_index(seq: VideoSequence) -> int:
    """The first frame to initialise on: a valid box with both sides at least 4 px and at
    least a quarter of the sequence's median box area (a target emerging from occlusion
    shows a sliver first, which no tracker can start from)."""
    valid = seq.valid_indices
    if len(valid) == 0:
        raise ValueError(f"{seq.name}: no frame with a valid ground-truth box")
    boxes = seq.boxes_xywh_px[valid]
    area = boxes[:, 2] * boxes[:, 3]
    ok = (
        (boxes[:, 2] >= MIN_START_SIDE_PX)
        & (boxes[:, 3] >= MIN_START_SIDE_PX)
        & (area >= MIN_START_AREA_OF_MEDIAN * float(np.median(area)))
    )
    return int(valid[np.flatnonzero(ok)[0]]) if ok.any() else int(valid[0])


def run_sequence(
    name: str,
    make_tracker: Callable[[], Tracker],
    seq: VideoSequence,
    max_frames: int | None = None,
) -> SequenceRun:
    """Initialise on the first frame's ground truth, then ``update`` on every later frame.

    A sequence whose target is absent or only emerging at the start (sim exports) starts
    at :func:`start_index`; ``max_frames`` counts from there.
    """
    start = start_index(seq)
    frame_paths = seq.frame_paths[start:]
    gt = seq.boxes_xywh_px[start:]
    n = len(frame_paths) if max_frames is None else min(len(frame_paths), max_frames)
    tracker = make_tracker()
    boxes = np.zeros((n, 4))
    scores = np.zeros(n)
    first_gt = gt[0]
    elapsed = 0.0
    for i in range(n):
        frame = cv2.imread(str(frame_paths[i]), cv2.IMREAD_COLOR)
        if frame is None:
            raise FileNotFoundError(f"{frame_paths[i]}: cannot read image")
        if i == 0:
            tracker.init(frame, tuple(float(v) for v in first_gt))  # type: ignore[arg-type]
            boxes[0], scores[0] = first_gt, 1.0
            continue
        t0 = time.perf_counter()
        result = tracker.update(frame)
        elapsed += time.perf_counter() - t0
        boxes[i], scores[i] = result.box_xywh, result.score
    metrics = evaluate_sequence(seq.name, boxes, gt[:n])
    ious = frame_ious(boxes, gt[:n])
    return SequenceRun(name, seq.name, boxes, scores, metrics, elapsed, n - 1, ious)
