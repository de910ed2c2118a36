"""OPE metrics against a hand-computed toy sequence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker.eval.metrics import evaluate_sequence, iou_xywh, summarise

GT = np.array([[0, 0, 10, 10]] * 4 + [[np.nan, np.nan, np.nan, np.nan]], dtype=float)
PRED = np.array(
    [
        [0, 0, 10, 10],  # IoU 1, error 0
        [5, 0, 10, 10],  # IoU 50/150, error 5
        [0, 0, 20, 20],  # IoU 100/400, error sqrt(50)
        [30, 40, 10, 10],  # IoU 0, error 50
        [0, 0, 10, 10],  # ground truth missing: left out
    ],
    dtype=float,
)


def test_iou_hand_values() -> None:
    assert iou_xywh(PRED[:4], GT[:4]) == pytest.approx([1.0, 1 / 3, 0.25, 0.0])


def test_success_precision_and_normalised_precision() -> None:
    m = evaluate_sequence("toy", PRED, GT)
    assert m.frames == 4
    # IoU > t: 3/4 for t in 0..0.2 (5 thresholds), 2/4 at 0.25 and 0.3, 1/4 up to 0.95, 0 at 1.
    assert m.success_curve[:5] == pytest.approx([0.75] * 5)
    assert m.success_curve[5:7] == pytest.approx([0.5, 0.5])
    assert m.success_curve[7:20] == pytest.approx([0.25] * 13)
    assert m.success_curve[20] == 0.0
    assert math.isclose(m.success_auc, 8 / 21)
    assert math.isclose(m.precision_20px, 0.75)
    assert math.isclose(m.precision_curve[5], 0.5)  # error <= 5 px: frames 0 and 1
    # Normalised errors 0, 0.5, 0.707, 5: only frame 0 below 0.5, frames 0-1 at 0.5.
    assert math.isclose(m.norm_precision, (50 * 0.25 + 0.5) / 51)
    assert math.isclose(m.mean_iou, (1 + 1 / 3 + 0.25) / 4)


def test_overall_averages_sequences_equally() -> None:
    a = evaluate_sequence("a", PRED, GT)
    b = evaluate_sequence("b", GT[:4], GT[:4])  # perfect: AUC 20/21 (IoU 1 is not > 1)
    overall = summarise([a, b])
    assert math.isclose(b.success_auc, 20 / 21)
    assert math.isclose(overall.success_auc, (8 / 21 + 20 / 21) / 2)
    assert overall.frames == 8


def test_shape_mismatch_is_an_error() -> None:
    with pytest.raises(ValueError, match="toy"):
        evaluate_sequence("toy", PRED[:3], GT)


def test_run_starts_at_the_first_frame_with_a_box(tmp_path) -> None:
    from tests.tracker.train.synthetic import write_synthetic_got10k
    from tracker.eval.runner import run_sequence
    from tracker.train.datasets import read_got10k
    from tracker.types import TrackResult

    root = write_synthetic_got10k(tmp_path / "d", sequences=1, frames=4)
    gt_file = root / "SYN_000" / "groundtruth.txt"
    rows = gt_file.read_text().splitlines()
    gt_file.write_text("\n".join(["0,0,0,0", *rows[1:]]) + "\n")
    (seq,) = read_got10k(root)

    class Still:
        def init(self, frame, box) -> None:
            self.box = tuple(box)

        def update(self, frame) -> TrackResult:
            return TrackResult(self.box, 1.0, False)

    run = run_sequence("still", Still, seq)
    assert run.updates == 2 and run.metrics.frames == 3
    expected = [float(v) for v in rows[1].split(",")]
    assert run.boxes_xywh_px[0].tolist() == expected


def test_run_skips_a_sliver_of_an_emerging_target(tmp_path) -> None:
    from tests.tracker.train.synthetic import write_synthetic_got10k
    from tracker.eval.runner import start_index
    from tracker.train.datasets import read_got10k

    root = write_synthetic_got10k(tmp_path / "d", sequences=1, frames=6)
    gt_file = root / "SYN_000" / "groundtruth.txt"
    rows = gt_file.read_text().splitlines()
    # absent, a 1x1 sliver, a 9x2 sliver, then the real boxes.
    gt_file.write_text("\n".join(["0,0,0,0", "5,5,1,1", "5,5,9,2", *rows[3:]]) + "\n")
    (seq,) = read_got10k(root)
    assert start_index(seq) == 3
