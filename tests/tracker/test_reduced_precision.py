"""The bf16 mode agrees with fp32 step by step; BN folding is exact in fp32."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.tracker.helpers import trained_like_model
from tracker import SiamAPNTracker, TrackerConfig
from tracker.agreement import box_iou, stepwise_iou
from tracker.inference import cpu_supports_bf16, fold_batchnorm

SEQUENCES = ("uav123_10fps_person11", "dtb70_Surfing06", "uavdt_S1301")


def _read_sequence(root: Path, name: str, step: int, count: int):
    folder = root / "sot" / name
    files = sorted((folder / "img").glob("*.jpg"))
    boxes = [
        tuple(float(v) for v in line.split(","))
        for line in (folder / "groundtruth.txt").read_text().splitlines()
        if line.strip()
    ]
    picks = list(range(0, len(files), step))[:count]
    frames = [cv2.imread(str(files[i]), cv2.IMREAD_COLOR) for i in picks]
    return frames, boxes[0]


def test_box_iou() -> None:
    assert box_iou((0, 0, 10, 10), (0, 0, 10, 10)) == pytest.approx(1.0)
    assert box_iou((0, 0, 10, 10), (5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert box_iou((0, 0, 10, 10), (20, 20, 5, 5)) == 0.0


def test_fold_batchnorm_is_exact_in_fp32() -> None:
    model = trained_like_model(seed=2)
    folded = fold_batchnorm(trained_like_model(seed=2))
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    z, x = torch.rand(1, 3, 127, 127) * 255, torch.rand(1, 3, 287, 287) * 255
    with torch.inference_mode():
        a = model.track(x, model.template(z))
        b = folded.track(x, folded.template(z))
    for name in ("cls1", "cls2", "cls3", "loc", "shape"):
        torch.testing.assert_close(getattr(b, name), getattr(a, name), rtol=1e-3, atol=1e-4)


@pytest.mark.skipif(not cpu_supports_bf16(), reason="CPU has no native bf16")
def test_bf16_agrees_with_fp32_step_by_step_on_real_frames(shared_data) -> None:
    model = trained_like_model(seed=0)
    ious = []
    for name in SEQUENCES:
        frames, box = _read_sequence(shared_data, name, step=12, count=5)
        ious += stepwise_iou(
            SiamAPNTracker(model, TrackerConfig(precision="fp32")),
            SiamAPNTracker(model, TrackerConfig(precision="bf16")),
            frames,
            box,
        )
    assert len(ious) == 12
    assert float(np.mean(ious)) >= 0.95
