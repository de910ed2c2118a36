"""``follow eval`` on a few frames of a real aerial sequence with OpenCV's MIL."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from follow.cli import main
from tracker.eval.baselines import ContribTrackerMissingError, OpenCVTracker, opencv_factory
from tracker.eval.metrics import iou_xywh
from tracker.types import Tracker

SEQ = "uav123_10fps_person11"


@pytest.mark.integration
def test_follow_eval_mil_writes_tables_and_plots(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    rc = main(
        [
            "eval",
            str(shared_data / "sot"),
            "--sequence",
            SEQ,
            "--tracker",
            "mil",
            "--max-frames",
            "6",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    with (out / "per_sequence.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["sequence"] for r in rows] == [SEQ]
    assert int(rows[0]["frames"]) == 6
    assert 0.0 <= float(rows[0]["success_auc"]) <= 1.0 and float(rows[0]["fps"]) > 0
    # MIL stays on a walking person for six frames at 10 fps.
    assert float(rows[0]["precision_20px"]) >= 0.5
    overall = (out / "overall.csv").read_text().splitlines()
    assert overall[0].startswith("tracker,sequences,frames,success_auc")
    for name in ("success.png", "precision.png", "norm_precision.png"):
        image = cv2.imread(str(out / name))
        assert image is not None and image.shape[0] > 100
    boxes = np.loadtxt(out / "boxes" / "mil" / f"{SEQ}.txt", delimiter=",")
    assert boxes.shape == (6, 4)


def test_opencv_baseline_satisfies_the_tracker_interface() -> None:
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
    frame = cv2.resize(texture, (160, 120), interpolation=cv2.INTER_NEAREST)
    cv2.rectangle(frame, (60, 40), (90, 80), (0, 200, 255), -1)
    cv2.circle(frame, (75, 60), 8, (255, 0, 0), -1)
    tracker = OpenCVTracker("mil")
    assert isinstance(tracker, Tracker)
    tracker.init(frame, (60.0, 40.0, 31.0, 41.0))
    result = tracker.update(frame)
    iou = iou_xywh(np.array([result.box_xywh]), np.array([[60.0, 40.0, 31.0, 41.0]]))
    assert iou[0] > 0.5 and not result.lost


def test_missing_contrib_tracker_names_the_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        opencv_factory("csrt")
    except ContribTrackerMissingError:
        pass
    else:
        pytest.skip("this OpenCV build has the contrib trackers")
    rc = main(["eval", str(tmp_path), "--tracker", "csrt", "--out", str(tmp_path / "o")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "opencv-contrib-python-headless" in err or "no sequences" in err


@pytest.mark.integration
def test_follow_eval_siamapn_and_mil_side_by_side(shared_data: Path, tmp_path: Path) -> None:
    from tracker import build_siamapn, save_checkpoint

    weights = tmp_path / "random.pt"
    save_checkpoint(weights, build_siamapn(), {"note": "random init, for the test"})
    out = tmp_path / "eval"
    rc = main(
        [
            "eval",
            str(shared_data / "sot"),
            "--sequence",
            SEQ,
            "--tracker",
            "siamapn",
            "--weights",
            str(weights),
            "--tracker",
            "mil",
            "--max-frames",
            "3",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    with (out / "overall.csv").open() as fh:
        rows = {r["tracker"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"siamapn", "mil"}
    assert all(int(r["frames"]) == 3 and float(r["fps"]) > 0 for r in rows.values())
    with (out / "scores.csv").open() as fh:
        scores = list(csv.DictReader(fh))
    # Frames 1 and 2 of each tracker (frame 0 is the initialisation).
    assert sorted((r["tracker"], int(r["frame"])) for r in scores) == [
        ("mil", 1),
        ("mil", 2),
        ("siamapn", 1),
        ("siamapn", 2),
    ]
    assert all(0.0 <= float(r["iou"]) <= 1.0 for r in scores)
    with (out / "calibration.csv").open() as fh:
        cal = {r["tracker"]: r for r in csv.DictReader(fh)}
    assert set(cal) == {"siamapn", "mil"}
    assert all(int(r["on_target_frames"]) + int(r["off_target_frames"]) <= 2 for r in cal.values())


def test_siamapn_without_weights_runs_the_shipped_checkpoint(
    tmp_path: Path, shared_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import tracker.weights

    args = ["eval", str(shared_data / "sot"), "--tracker", "siamapn", "--max-frames", "3",
            "--sequence", "dtb70_Surfing06", "--out", str(tmp_path / "a")]  # fmt: skip
    assert main(args) == 0
    monkeypatch.setattr(tracker.weights, "_WEIGHTS_DIR", tmp_path / "nowhere")
    assert main([*args[:-1], str(tmp_path / "b")]) == 2  # missing: an error, never random


@pytest.mark.parametrize(
    "param", ["no_such=1", "penalty_k", "penalty_k=fast", "window_influence=2.0"]
)
def test_bad_tracker_param_is_a_usage_error(
    param: str, tmp_path: Path, shared_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tracker import build_siamapn, save_checkpoint

    weights = tmp_path / "random.pt"
    save_checkpoint(weights, build_siamapn(), {"note": "random init, for the test"})
    rc = main(
        [
            "eval", str(shared_data / "sot"), "--tracker", "siamapn", "--weights", str(weights),
            "--tracker-param", param, "--out", str(tmp_path / "o"),
        ]
    )  # fmt: skip
    assert rc == 2
    err = capsys.readouterr().err
    assert param.split("=")[0] in err or "window_influence" in err


def test_tracker_params_reach_the_tracker() -> None:
    from follow.cli.eval import _tracker_params

    assert _tracker_params(["penalty_k=0.1", "lost_after_frames=5"]) == {
        "penalty_k": 0.1,
        "lost_after_frames": 5,
    }


def test_nanotrack_baseline_runs_from_a_given_folder(tmp_path: Path, shared_data: Path) -> None:
    models = shared_data.parent / "models" / "nanotrack" / "v2"
    if not models.is_dir():
        pytest.skip("shared/models/nanotrack absent")
    args = ["eval", str(shared_data / "sot"), "--tracker", "nanotrack", "--max-frames", "20",
            "--sequence", "uavdt_S1301", "--out", str(tmp_path / "a")]  # fmt: skip
    assert main([*args, "--nanotrack-dir", str(models)]) == 0
    rows = (tmp_path / "a" / "per_sequence.csv").read_text().splitlines()
    auc = float(next(r for r in rows if r.startswith("nanotrack,")).split(",")[3])
    assert auc > 0.5  # a real-trained tracker on a real aerial car
    assert main(args) == 2  # no folder given: a usage error
    assert main([*args, "--nanotrack-dir", str(tmp_path)]) == 2  # no graphs there
