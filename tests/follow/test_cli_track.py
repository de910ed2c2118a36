"""``follow track`` runs headless on a generated clip and writes the MP4 and the CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from follow.cli import main


def _write_clip(path: Path, n_frames: int) -> None:
    rng = np.random.default_rng(0)
    background = cv2.resize(rng.integers(0, 256, (12, 16, 3), dtype=np.uint8), (160, 120))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (160, 120))
    assert writer.isOpened()
    for k in range(n_frames):
        frame = background.copy()
        frame[30 + k : 60 + k, 20 + 2 * k : 45 + 2 * k] = (30, 220, 250)
        writer.write(frame)
    writer.release()


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "track.csv").open() as f:
        return list(csv.DictReader(f))


def _video_frames(path: Path) -> int:
    capture = cv2.VideoCapture(str(path))
    count = 0
    while capture.read()[0]:
        count += 1
    capture.release()
    return count


@pytest.mark.integration
def test_track_video_writes_annotated_mp4_and_csv(tmp_path, capsys) -> None:
    clip = tmp_path / "clip.mp4"
    _write_clip(clip, 5)
    out = tmp_path / "out"
    rc = main(
        ["track", str(clip), "--init", "20,30,25,30", "--out", str(out), "--precision", "fp32"]
    )
    assert rc == 0
    rows = _rows(out)
    assert [int(r["frame"]) for r in rows] == [0, 1, 2, 3, 4]
    assert list(rows[0]) == ["frame", "x", "y", "w", "h", "score", "lost", "ms"]
    assert [float(rows[0][k]) for k in "xywh"] == [20.0, 30.0, 25.0, 30.0]
    for row in rows[1:]:
        assert np.isfinite([float(row[k]) for k in ("x", "y", "w", "h", "score", "ms")]).all()
        assert row["lost"] in {"0", "1"}
    assert _video_frames(out / "track.mp4") == 5
    assert "frame 5/5" in capsys.readouterr().err


@pytest.mark.integration
def test_track_image_folder(tmp_path) -> None:
    folder = tmp_path / "img"
    folder.mkdir()
    rng = np.random.default_rng(1)
    for k in range(3):
        cv2.imwrite(
            str(folder / f"{k:05d}.png"), rng.integers(0, 256, (90, 120, 3), dtype=np.uint8)
        )
    out = tmp_path / "out"
    assert main(["track", str(folder), "--init", "10,10,30,30", "--out", str(out)]) == 0
    assert len(_rows(out)) == 3
    assert _video_frames(out / "track.mp4") == 3


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["track", "missing.mp4", "--init", "1,2,3,4"], "no such video"),
        (["track", "CLIP", "--init", "1,2,3"], "four numbers"),
        (["track", "CLIP", "--init", "1,2,0,4"], "positive width"),
        (["track", "CLIP", "--init", "1,2,3,4", "--weights", "none.pth"], "none.pth"),
    ],
)
def test_bad_arguments_exit_2_with_a_reason(tmp_path, capsys, argv, message) -> None:
    clip = tmp_path / "clip.mp4"
    _write_clip(clip, 2)
    argv = [str(clip) if a == "CLIP" else a for a in argv] + ["--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def _weights_logged(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if "weights" in r.getMessage()]


@pytest.mark.integration
def test_track_without_weights_runs_the_shipped_checkpoint(tmp_path, caplog) -> None:
    from tracker.weights import shipped_weights_path

    clip = tmp_path / "clip.mp4"
    _write_clip(clip, 3)
    out = tmp_path / "out"
    caplog.set_level("INFO")
    rc = main(["track", str(clip), "--init", "20,30,25,30", "--out", str(out)])
    assert rc == 0
    assert any(str(shipped_weights_path()) in m for m in _weights_logged(caplog))
    # The same frames with explicitly random weights give other boxes.
    out_random = tmp_path / "random"
    rc = main(["track", str(clip), "--init", "20,30,25,30", "--out", str(out_random),
               "--weights", "random"])  # fmt: skip
    assert rc == 0
    assert any("--weights random" in m for m in _weights_logged(caplog))
    assert _rows(out)[1:] != _rows(out_random)[1:]


def test_track_with_the_shipped_checkpoint_missing_is_an_error(tmp_path, monkeypatch, capsys):
    import tracker.weights

    monkeypatch.setattr(tracker.weights, "_WEIGHTS_DIR", tmp_path / "nowhere")
    clip = tmp_path / "clip.mp4"
    _write_clip(clip, 2)
    rc = main(["track", str(clip), "--init", "20,30,25,30", "--out", str(tmp_path / "o")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "shipped SiamAPN checkpoint not found" in err and "--weights random" in err
