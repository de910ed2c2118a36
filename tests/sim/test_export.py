"""Dataset export (GOT-10k layout) and the ``follow sim`` commands."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from follow.cli import main
from sim.export import ExportOptions, cover_level, export_dataset
from sim.scenario import Scenario, scenario_from_dict

SMALL = {
    "name": "tiny",
    "seed": 9,
    "duration_s": 10.0,
    "camera": {"width_px": 160, "height_px": 120, "fps": 10},
    "world": {"size_m": 40.0, "texel_m": 0.1},
    "targets": [
        {
            "kind": "person",
            "motion": {
                "type": "random_walk",
                "start_ne_m": [10, 0],
                "speed_m_s": 2.0,
                "bounds_radius_m": 6.0,
            },
        }
    ],
    "occluders": [{"kind": "tree", "centre_ne_m": [14, 2], "size_m": [4, 4], "height_m": 6}],
}


@pytest.fixture
def tiny() -> Scenario:
    return scenario_from_dict(SMALL)


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_export_writes_got10k_folders(tiny: Scenario, tmp_path: Path) -> None:
    summaries = export_dataset(tiny, tmp_path, ExportOptions(sequences=2, frames=6, seed=1))
    assert [s.name for s in summaries] == ["tiny_0001", "tiny_0002"]
    assert _lines(tmp_path / "list.txt") == ["tiny_0001", "tiny_0002"]
    for s in summaries:
        d = tmp_path / s.name
        frames = sorted(d.glob("*.jpg"))
        assert [f.name for f in frames] == [f"{i:08d}.jpg" for i in range(1, 7)]
        img = cv2.imread(str(frames[0]))
        assert img is not None and img.shape == (120, 160, 3)
        boxes = [tuple(float(v) for v in line.split(",")) for line in _lines(d / "groundtruth.txt")]
        absent = [int(v) for v in _lines(d / "absence.label")]
        cover = [int(v) for v in _lines(d / "cover.label")]
        frac = [float(v) for v in _lines(d / "visible_fraction.txt")]
        cut = [int(v) for v in _lines(d / "cut_by_image.label")]
        assert len(boxes) == len(absent) == len(cover) == len(frac) == len(cut) == 6
        for box, a, c, f in zip(boxes, absent, cover, frac, strict=True):
            assert len(box) == 4 and 0 <= c <= 8 and 0.0 <= f <= 1.0
            assert a == (1 if box[2] == 0.0 and box[3] == 0.0 else 0)
            assert c == cover_level(f)
            if not a:
                x, y, w, h = box
                assert x >= -1e-3 and y >= -1e-3 and x + w <= 160 + 1e-3 and y + h <= 120 + 1e-3
        assert s.visible_frames == absent.count(0)
        truth = _lines(d / "world_truth.csv")
        assert truth[0].startswith("t_s,north_m") and len(truth) == 7
        assert "object_class: person" in (d / "meta_info.ini").read_text()


def test_export_is_reproducible_and_sequences_differ(tiny: Scenario, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    export_dataset(tiny, a, ExportOptions(sequences=2, frames=3, seed=5))
    export_dataset(tiny, b, ExportOptions(sequences=2, frames=3, seed=5))
    for name in ("tiny_0001", "tiny_0002"):
        assert (a / name / "groundtruth.txt").read_text() == (
            b / name / "groundtruth.txt"
        ).read_text()
        assert (a / name / "00000002.jpg").read_bytes() == (b / name / "00000002.jpg").read_bytes()
    assert (a / "tiny_0001" / "00000001.jpg").read_bytes() != (
        a / "tiny_0002" / "00000001.jpg"
    ).read_bytes()


def test_randomised_export_varies_the_look(tiny: Scenario, tmp_path: Path) -> None:
    export_dataset(tiny, tmp_path, ExportOptions(sequences=3, frames=2, seed=2, randomise=True))
    means = []
    for i in (1, 2, 3):
        img = cv2.imread(str(tmp_path / f"tiny_{i:04d}" / "00000001.jpg"))
        assert img is not None
        means.append(img.reshape(-1, 3).mean(axis=0))
    spread = np.ptp(np.array(means), axis=0).max()
    assert spread > 5.0  # different grounds, light and tint
    metas = {(tmp_path / f"tiny_{i:04d}" / "meta_info.ini").read_text() for i in (1, 2, 3)}
    assert len(metas) == 3


def test_cover_levels() -> None:
    assert [cover_level(f) for f in (0.0, 0.01, 0.2, 0.5, 0.89, 0.95, 1.0)] == [0, 1, 2, 4, 6, 7, 8]


def _write(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "scenario.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_cli_export_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, SMALL)
    out = tmp_path / "data"
    rc = main(
        [
            "sim",
            "export-dataset",
            "--scenario",
            str(path),
            "--sequences",
            "1",
            "--frames",
            "2",
            "--out",
            str(out),
            "--seed",
            "3",
        ]
    )
    assert rc == 0
    assert len(list((out / "tiny_0001").glob("*.jpg"))) == 2
    err = capsys.readouterr().err
    assert "[1/1] tiny_0001" in err


def test_cli_render_saves_frames_with_the_box(tmp_path: Path) -> None:
    path = _write(tmp_path, SMALL)
    rc = main(
        ["sim", "render", "--scenario", str(path), "--out", str(tmp_path / "png"), "--frames", "3"]
    )
    assert rc == 0
    pngs = sorted((tmp_path / "png").glob("*.png"))
    assert len(pngs) == 3
    img = cv2.imread(str(pngs[0]))
    assert img is not None
    yellow = (img[..., 0] < 60) & (img[..., 1] > 200) & (img[..., 2] > 200)
    assert yellow.any()


def test_cli_bad_scenario_exits_2_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = dict(SMALL, camera={"fps": -1})
    path = _write(tmp_path, bad)
    rc = main(["sim", "render", "--scenario", str(path), "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "scenario.yaml" in err and "camera.fps" in err
    assert (
        main(
            [
                "sim",
                "export-dataset",
                "--scenario",
                str(tmp_path / "missing.yaml"),
                "--sequences",
                "1",
                "--out",
                str(tmp_path / "y"),
            ]
        )
        == 2
    )
