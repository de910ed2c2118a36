"""The lost-score calibration against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker.eval.calibration import calibrate_lost_score, frame_ious


def test_frame_ious_marks_absent_targets_nan() -> None:
    pred = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10]], float)
    gt = np.array([[0, 0, 10, 10], [5, 0, 10, 10], [np.nan, np.nan, np.nan, np.nan]])
    ious = frame_ious(pred, gt)
    assert ious[0] == pytest.approx(1.0)
    assert ious[1] == pytest.approx(50 / 150)
    assert math.isnan(ious[2])


def test_separable_scores_give_a_threshold_between_the_classes() -> None:
    scores = np.array([0.9, 0.8, 0.7, 0.2, 0.1, 0.3, 0.5])
    ious = np.array([0.9, 0.6, 0.5, 0.0, np.nan, 0.05, 0.3])  # last is ambiguous
    cal = calibrate_lost_score(scores, ious)
    assert (cal.on_target_frames, cal.off_target_frames) == (3, 3)
    assert 0.3 < cal.threshold <= 0.7
    assert cal.balanced_accuracy == pytest.approx(1.0)
    assert cal.on_p50 == pytest.approx(0.8)
    assert cal.off_p50 == pytest.approx(0.2)


def test_overlapping_scores_give_the_best_balanced_accuracy() -> None:
    # on: 0.6, 0.5, 0.2 ; off: 0.4, 0.1. Threshold 0.5: keeps 2/3 on, catches 2/2 off.
    scores = np.array([0.6, 0.5, 0.2, 0.4, 0.1])
    ious = np.array([0.8, 0.8, 0.8, 0.0, 0.0])
    cal = calibrate_lost_score(scores, ious)
    assert cal.threshold == pytest.approx(0.5)
    assert cal.balanced_accuracy == pytest.approx((2 / 3 + 1.0) / 2)


def test_one_class_missing_gives_no_threshold() -> None:
    cal = calibrate_lost_score(np.array([0.9, 0.8]), np.array([0.9, 0.7]))
    assert math.isnan(cal.threshold)
    assert cal.off_target_frames == 0


def test_shape_mismatch_is_an_error() -> None:
    with pytest.raises(ValueError, match="differ"):
        calibrate_lost_score(np.zeros(3), np.zeros(2))
