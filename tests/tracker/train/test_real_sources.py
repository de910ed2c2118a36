"""Real-data training inputs: the crop511 reader, the validation split guard, pair mirroring."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tracker.train.augment import PhotometricConfig
from tracker.train.config import config_from_mapping
from tracker.train.datasets import read_crop511
from tracker.train.errors import DatasetError, TrainConfigError
from tracker.train.sampler import PairSampler, PairSource, SamplerConfig

TRAIN_SOT = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "train-sot"
_PLAIN = PhotometricConfig(color_std=0.0, blur_prob=0.0)


def _write_crop511(root: Path, name: str, frames: int = 3, size_px: int = 511) -> None:
    """A crop511 folder: a bright box centred at (255, 255) on a textured background."""
    folder = root / name / "img"
    folder.mkdir(parents=True)
    rng = np.random.default_rng(len(name))
    rows = []
    for f in range(frames):
        img = cv2.resize(rng.integers(0, 255, (16, 16, 3), dtype=np.uint8), (size_px, size_px))
        w, h = 40, 60
        x, y = size_px // 2 - w // 2, size_px // 2 - h // 2
        cv2.rectangle(img, (x, y), (x + w, y + h), (255, 255, 255), -1)
        cv2.rectangle(img, (x, y), (x + w // 2, y + h), (0, 0, 255), -1)  # left half red
        cv2.imwrite(str(folder / f"{f + 1:08d}.jpg"), img)
        rows.append(f"{x},{y},{w},{h}")
    (root / name / "groundtruth.txt").write_text("\n".join(rows) + "\n")


def test_crop511_reader_filters_by_name(tmp_path: Path) -> None:
    for n in ("a", "b", "c"):
        _write_crop511(tmp_path, n)
    assert [s.name for s in read_crop511(tmp_path)] == ["a", "b", "c"]
    assert [s.name for s in read_crop511(tmp_path, exclude=("b",))] == ["a", "c"]
    assert [s.name for s in read_crop511(tmp_path, include=("c",))] == ["c"]
    with pytest.raises(DatasetError, match="no sequence named 'z'"):
        read_crop511(tmp_path, exclude=("z",))


def test_crop511_reader_rejects_frames_that_are_not_511(tmp_path: Path) -> None:
    _write_crop511(tmp_path, "small", size_px=300)
    with pytest.raises(DatasetError, match="511x511"):
        read_crop511(tmp_path)


@pytest.mark.skipif(not TRAIN_SOT.is_dir(), reason="shared/data/train-sot not present")
def test_crop511_reader_reads_the_real_training_crops() -> None:
    seqs = read_crop511(TRAIN_SOT)
    assert len(seqs) == 39 and sum(len(s) for s in seqs) == 4128
    # pysot crop511: every target is centred at (255, 255) in its crop.
    centres = np.concatenate([s.boxes_xywh_px[:, :2] + s.boxes_xywh_px[:, 2:] / 2 for s in seqs])
    assert np.abs(centres - 255.0).max() < 1.5


def _config(validation: list[str], exclude: list[str]) -> dict[str, object]:
    return {
        "out_dir": "runs/x",
        "epochs": 2,
        "optim": {"warmup_epochs": 1},
        "validation": {"path": "data/crops", "sequences": validation},
        "sources": [{"type": "crop511", "path": "data/crops/", "exclude": exclude}],
    }


def test_a_validation_sequence_that_a_source_would_draw_is_refused() -> None:
    cfg = config_from_mapping(_config(["a", "b"], ["a", "b"]), "ok.yaml")
    assert cfg.validation is not None and cfg.validation.sequences == ("a", "b")
    with pytest.raises(TrainConfigError, match=r"bad\.yaml: sources\[0\]\.exclude: .*'b'"):
        config_from_mapping(_config(["a", "b"], ["a"]), "bad.yaml")


def test_exclude_is_only_for_crop511_sources() -> None:
    data = {
        "out_dir": "x",
        "epochs": 2,
        "optim": {"warmup_epochs": 1},
        "sources": [{"type": "sim", "path": "p", "exclude": ["a"]}],
    }
    with pytest.raises(TrainConfigError, match="crop511 sources only"):
        config_from_mapping(data, "x.yaml")


def test_a_mirrored_pair_mirrors_template_search_and_box_together(tmp_path: Path) -> None:
    _write_crop511(tmp_path, "a")
    seqs = tuple(read_crop511(tmp_path))
    plain = {
        "template_photometric": _PLAIN,
        "search_photometric": _PLAIN,
        "negative_prob": 0.0,
        "search_shift_px": 40.0,
    }
    straight = PairSampler([PairSource("a", seqs)], SamplerConfig(**plain), 8, seed=1)  # type: ignore[arg-type]
    mirrored = PairSampler(
        [PairSource("a", seqs)],
        SamplerConfig(flip_prob=1.0, **plain),  # type: ignore[arg-type]
        8,
        seed=1,
    )
    for i in range(4):
        a, b = straight.pair(0, i), mirrored.pair(0, i)
        np.testing.assert_array_equal(b.template, a.template[:, :, ::-1])
        np.testing.assert_array_equal(b.search, a.search[:, :, ::-1])
        x1, y1, x2, y2 = a.search_box_xyxy_px
        np.testing.assert_allclose(b.search_box_xyxy_px, [286 - x2, y1, 286 - x1, y2], atol=1e-4)
        # The red half of the target is now on the right of the box.
        bx1, _, bx2, _ = (round(float(v)) for v in b.search_box_xyxy_px)
        cy = round(float(y1 + y2) / 2)
        left, right = b.search[:, cy, bx1 + 3], b.search[:, cy, bx2 - 3]
        assert right[2] > 200 and right[1] < 60 and left[1] > 200
