"""Crop validation: the pairs, the on/off-target split and the balanced accuracy."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tracker.eval.crop_validation import CropValidation, balanced_accuracy, validate_crops
from tracker.train.datasets import read_crop511


def test_balanced_accuracy_counts_both_sides() -> None:
    on, off = np.array([0.9, 0.8, 0.2]), np.array([0.1, 0.95])
    assert balanced_accuracy(on, off, 0.5) == pytest.approx(0.5 * (2 / 3 + 1 / 2))
    v = CropValidation(np.array([0.9, 0.6, 0.05]), np.array([0.9, 0.8, 0.7]), np.array([0.1]))
    assert v.on_target_scores.tolist() == [0.9, 0.8]
    assert v.off_target_scores.tolist() == [0.7, 0.1]  # the drifted positive and the negative
    threshold, best = v.best_threshold()
    assert best == 1.0 and 0.7 < threshold <= 0.8


class _Oracle:
    """Finds the white target by its brightness; scores 1 when it sees one, else 0."""

    def init(self, frame_bgr: np.ndarray, box_xywh: Sequence[float]) -> None:
        self.size = box_xywh[2:]

    def update(self, frame_bgr: np.ndarray) -> Any:
        ys, xs = np.nonzero((frame_bgr > 200).all(axis=2))
        if xs.size == 0:
            return type("R", (), {"box_xywh": (0, 0, 1, 1), "score": 0.0})()
        box = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
        return type("R", (), {"box_xywh": box, "score": 1.0})()


def _write_crop511(root: Path, name: str, frames: int, target: bool = True) -> None:
    """Dark textured 511 x 511 crops, with a white 40 x 60 target at the centre."""
    (root / name / "img").mkdir(parents=True)
    rng = np.random.default_rng(len(name))
    rows = []
    for k in range(frames):
        img = cv2.resize(rng.integers(0, 100, (16, 16, 3), dtype=np.uint8), (511, 511))
        if target:
            img[225:285, 235:275] = 255
        cv2.imwrite(str(root / name / "img" / f"{k + 1:08d}.jpg"), img)
        rows.append("235,225,40,60")
    (root / name / "groundtruth.txt").write_text("\n".join(rows) + "\n")


def test_validate_crops_shifts_the_search_and_draws_negatives(tmp_path: Path) -> None:
    _write_crop511(tmp_path, "a", frames=5)
    _write_crop511(tmp_path, "b", frames=5, target=False)  # b's crops show no target
    result = validate_crops(_Oracle, read_crop511(tmp_path, include=("a", "b")), frame_step=1)
    assert result.ious.size == 8 and result.negative_scores.size == 8
    # a's positives are found where they were moved to; b's have no target to find.
    assert (result.ious[:4] > 0.5).all()
    assert (result.ious[4:] == 0).all() and (result.positive_scores[4:] == 0).all()
    # Off-target: b's 4 positives (nothing found) and 8 negatives, of which the 4 with b's
    # template against a's crops do see a (white) target: 8 of 12 rejected.
    assert result.separation(0.5) == pytest.approx(0.5 * (1.0 + 8 / 12))
