"""Tracker-only replay of a tracking sequence (``img/`` + ``groundtruth.txt``): the tracker
initialised on the first annotated frame, then run one pass; metrics from
``tracker.eval`` (success AUC, precision at 20 px, normalised precision)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from follow.outputs.report import AnnotatedVideoWriter
from follow.replay.errors import ReplayError
from follow.replay.plots import write_sequence_plots
from follow.replay.progress import ProgressBar
from follow.replay.setup import ReplaySettings
from follow.replay.trackers import build_image_tracker

__all__ = ["replay_sequence"]

_GT_BGR = (0, 220, 0)
_PRED_BGR = (0, 0, 255)


def _draw(image: np.ndarray, pred: np.ndarray, gt: np.ndarray, score: float, i: int) -> np.ndarray:
    img = image.copy()
    for box, colour in ((gt, _GT_BGR), (pred, _PRED_BGR)):
        if np.all(np.isfinite(box)) and box[2] > 0 and box[3] > 0:
            x, y, w, h = (round(float(v)) for v in box)
            cv2.rectangle(img, (x, y), (x + w, y + h), colour, 2)
    text = f"frame {i}  score {score:.2f}  (green: truth, red: tracker)"
    cv2.putText(img, text, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def replay_sequence(source: Path, out_dir: Path, settings: ReplaySettings) -> dict[str, Any]:
    """Run the tracker over the sequence into ``out_dir``; the summary."""
    from tracker.eval.metrics import evaluate_sequence
    from tracker.train.datasets import DatasetError, read_otb_sequence

    wall0 = time.perf_counter()
    name = "mil" if settings.tracker == "recorded" else settings.tracker
    try:
        seq = read_otb_sequence(source)
    except DatasetError as exc:
        raise ReplayError(str(exc)) from exc
    valid = seq.valid_indices
    if len(valid) == 0:
        raise ReplayError(f"{source}: no frame with a valid ground-truth box")
    start = int(valid[0])
    paths = seq.frame_paths[start:]
    gt = seq.boxes_xywh_px[start:]
    n = len(paths) if settings.max_frames is None else min(len(paths), settings.max_frames)
    tracker = build_image_tracker(name, settings.weights, settings.device)
    boxes = np.zeros((n, 4))
    scores = np.zeros(n)
    unreadable = 0
    update_s = 0.0
    out_dir.mkdir(parents=True, exist_ok=True)
    video = AnnotatedVideoWriter(out_dir / "replay.mp4", 10.0) if settings.write_video else None
    bar = ProgressBar(n, "replay", enabled=settings.progress)
    try:
        for i in range(n):
            image = cv2.imread(str(paths[i]), cv2.IMREAD_COLOR)
            if image is None:  # a damaged image: keep the last box, count it
                unreadable += 1
                if i == 0:
                    raise ReplayError(f"{paths[0]}: the first frame cannot be read")
                boxes[i], scores[i] = boxes[i - 1], 0.0
                continue
            if i == 0:
                tracker.init(image, tuple(float(v) for v in gt[0]))
                boxes[0], scores[0] = gt[0], 1.0
            else:
                t0 = time.perf_counter()
                result = tracker.update(image)
                update_s += time.perf_counter() - t0
                boxes[i], scores[i] = result.box_xywh, result.score
            if video is not None:
                video.write(_draw(image, boxes[i], gt[i], float(scores[i]), start + i))
            bar.update(i + 1)
    finally:
        bar.close()
        if video is not None:
            video.close()
    metrics = evaluate_sequence(seq.name, boxes, gt[:n])
    plots = write_sequence_plots(out_dir, metrics, scores, name)
    np.savetxt(out_dir / "boxes_xywh_px.txt", boxes, fmt="%.2f", delimiter=",")
    wall_s = time.perf_counter() - wall0
    return {
        "source_kind": "sequence",
        "source": str(source),
        "sequence": seq.name,
        "tracker": name,
        "weights": str(settings.weights) if settings.weights else None,
        "first_frame": start,
        "frames": n,
        "frames_in_sequence": len(seq),
        "frames_evaluated": metrics.frames,
        "success_auc": metrics.success_auc,
        "precision_20px": metrics.precision_20px,
        "norm_precision": metrics.norm_precision,
        "mean_iou": metrics.mean_iou,
        "tracker_fps": (n - 1) / update_s if update_s > 0 else None,
        "wall_s": wall_s,
        "input_damage": {"unreadable_frames": unreadable},
        "outputs": [
            *(p.name for p in plots),
            "boxes_xywh_px.txt",
            *(["replay.mp4"] if video is not None else []),
        ],
    }
