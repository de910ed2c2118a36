"""Pair sampler geometry, determinism and the dataset readers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.tracker.train.synthetic import write_synthetic_got10k
from tracker.train.augment import PhotometricConfig
from tracker.train.crops import context_side_px
from tracker.train.datasets import read_coco, read_got10k, read_otb
from tracker.train.errors import DatasetError
from tracker.train.sampler import PairSampler, PairSource, SamplerConfig

_PLAIN = PhotometricConfig(color_std=0.0, blur_prob=0.0)


def _sampler(root: Path, **kw: object) -> PairSampler:
    seqs = read_got10k(write_synthetic_got10k(root))
    cfg = SamplerConfig(template_photometric=_PLAIN, search_photometric=_PLAIN, **kw)  # type: ignore[arg-type]
    return PairSampler([PairSource("syn", tuple(seqs), frame_range=2)], cfg, 16, seed=3)


def test_unaugmented_search_box_is_centred_at_exemplar_scale(tmp_path: Path) -> None:
    s = _sampler(
        tmp_path,
        template_shift_px=0.0,
        template_scale=0.0,
        search_shift_px=0.0,
        search_scale=0.0,
        negative_prob=0.0,
    )
    pair = s.pair(0, 0)
    x1, y1, x2, y2 = pair.search_box_xyxy_px
    assert pair.template.shape == (3, 127, 127) and pair.search.shape == (3, 287, 287)
    assert math.isclose((x1 + x2) / 2, 143.0, abs_tol=0.01)
    assert math.isclose((y1 + y2) / 2, 143.0, abs_tol=0.01)
    # The target's context square maps to 127 px (286/286 px per px across the crop).
    w, h = x2 - x1, y2 - y1
    side = math.sqrt((w + (w + h) / 2) * (h + (w + h) / 2))
    assert math.isclose(side, 127 * 286 / 287, rel_tol=0.01)


def test_pairs_are_a_function_of_seed_epoch_and_index(tmp_path: Path) -> None:
    s = _sampler(tmp_path)
    a, b, c = s.pair(1, 5), s.pair(1, 5), s.pair(2, 5)
    assert np.array_equal(a.search, b.search) and np.array_equal(a.template, b.template)
    assert not np.array_equal(a.search, c.search)


def test_shift_and_scale_move_the_box_within_bounds(tmp_path: Path) -> None:
    s = _sampler(tmp_path, negative_prob=0.0)
    for i in range(8):
        x1, y1, x2, y2 = s.pair(0, i).search_box_xyxy_px
        assert abs((x1 + x2) / 2 - 143) <= 64 * 1.2 + 1
        assert abs((y1 + y2) / 2 - 143) <= 64 * 1.2 + 1


def test_context_side() -> None:
    assert math.isclose(context_side_px(40, 20), math.sqrt(70 * 50))


def test_readers_reject_bad_annotations(tmp_path: Path) -> None:
    seq = tmp_path / "seq"
    (seq / "img").mkdir(parents=True)
    (seq / "img" / "0001.jpg").write_bytes(b"")
    (seq / "groundtruth.txt").write_text("1,2,3\n")
    with pytest.raises(DatasetError, match=r"groundtruth.txt:1: expected 4 values"):
        read_otb(seq)
    (seq / "groundtruth.txt").write_text("1,2,3,x\n")
    with pytest.raises(DatasetError, match="not a number"):
        read_otb(seq)
    (seq / "groundtruth.txt").write_text("NaN,NaN,NaN,NaN\n")
    assert not read_otb(seq)[0].valid.any()


def test_coco_reader_makes_one_frame_sequences(tmp_path: Path) -> None:
    ann = tmp_path / "a.json"
    ann.write_text(
        '{"images": [{"id": 1, "file_name": "x.jpg"}], "annotations": ['
        '{"id": 5, "image_id": 1, "bbox": [1, 2, 30, 40], "iscrowd": 0},'
        '{"id": 6, "image_id": 1, "bbox": [1, 2, 30, 40], "iscrowd": 1},'
        '{"id": 7, "image_id": 1, "bbox": [1, 2, 3, 4], "iscrowd": 0}]}'
    )
    seqs = read_coco(ann, tmp_path)
    assert len(seqs) == 1 and seqs[0].boxes_xywh_px.tolist() == [[1, 2, 30, 40]]
    assert seqs[0].frame_paths == (tmp_path / "x.jpg",)


def test_lasot_reader_drops_occluded_and_out_of_view_frames(tmp_path: Path) -> None:
    from tracker.train.datasets import read_lasot

    seq = tmp_path / "cat" / "cat-1"
    (seq / "img").mkdir(parents=True)
    for i in range(3):
        (seq / "img" / f"{i + 1:08d}.jpg").write_bytes(b"")
    (seq / "groundtruth.txt").write_text("1,2,3,4\n1,2,3,4\n1,2,3,4\n")
    (seq / "full_occlusion.txt").write_text("0,1,0")
    (seq / "out_of_view.txt").write_text("0,0,1")
    (out,) = read_lasot(tmp_path)
    assert out.valid.tolist() == [True, False, False]
