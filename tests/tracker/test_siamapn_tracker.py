"""The SiamAPNTracker contract: results, lost flag, any frame size, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from tests.tracker.helpers import textured_frame, trained_like_model
from tracker import (
    NotInitialisedError,
    SiamAPNTracker,
    Tracker,
    TrackerConfig,
    TrackResult,
)

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_siamapn_tracker")


@pytest.fixture(scope="module")
def model():
    return trained_like_model(seed=1)


def test_satisfies_the_tracker_protocol(model) -> None:
    assert isinstance(SiamAPNTracker(model), Tracker)


def test_lost_flips_when_score_is_below_threshold(model) -> None:
    frame = textured_frame(240, 320, seed=4)
    probe = SiamAPNTracker(model)
    probe.init(frame, (100, 80, 40, 50))
    score = probe.update(frame).score
    results = {}
    for name, threshold in (("below", score + 1e-3), ("above", score - 1e-3)):
        config = TrackerConfig(lost_score_threshold=threshold, lost_after_frames=1)
        tracker = SiamAPNTracker(model, config)
        tracker.init(frame, (100, 80, 40, 50))
        results[name] = tracker.update(frame)
    assert isinstance(results["below"], TrackResult)
    assert results["below"].score == pytest.approx(score, abs=1e-9)
    assert results["below"].lost is True
    assert results["above"].lost is False
    assert results["below"].box_xywh == pytest.approx(results["above"].box_xywh)


def test_lost_only_after_consecutive_low_frames(model) -> None:
    frame = textured_frame(240, 320, seed=4)
    probe = SiamAPNTracker(model)
    probe.init(frame, (100, 80, 40, 50))
    high = max(probe.update(frame).score for _ in range(4)) + 1.0
    tracker = SiamAPNTracker(model, TrackerConfig(lost_score_threshold=high, lost_after_frames=3))
    tracker.init(frame, (100, 80, 40, 50))
    assert [tracker.update(frame).lost for _ in range(4)] == [False, False, True, True]
    tracker.init(frame, (100, 80, 40, 50))  # a new target starts the count again
    assert tracker.update(frame).lost is False


def test_a_good_frame_resets_the_low_count(model, monkeypatch) -> None:
    import tracker.siamapn_tracker as module

    scores = iter([0.1, 0.1, 0.9, 0.1, 0.1, 0.1])
    real = module.decide_step

    def scripted(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), score=next(scores))

    monkeypatch.setattr(module, "decide_step", scripted)
    frame = textured_frame(240, 320, seed=4)
    tracker = SiamAPNTracker(model, TrackerConfig(lost_score_threshold=0.5, lost_after_frames=3))
    tracker.init(frame, (100, 80, 40, 50))
    lost = [tracker.update(frame).lost for _ in range(6)]
    assert lost == [False, False, False, False, False, True]


def test_lost_after_frames_must_be_positive() -> None:
    with pytest.raises(ValueError, match="lost_after_frames"):
        TrackerConfig(lost_after_frames=0)


@pytest.mark.parametrize("size", [(24, 31), (480, 640), (1080, 1920), (700, 90)])
def test_any_frame_size(model, size) -> None:
    height, width = size
    frame = textured_frame(height, width, seed=5)
    tracker = SiamAPNTracker(model)
    tracker.init(frame, (width * 0.3, height * 0.3, max(2.0, width * 0.2), max(2.0, height * 0.2)))
    result = tracker.update(frame)
    x, y, w, h = result.box_xywh
    assert all(math.isfinite(v) for v in result.box_xywh)
    assert 10 <= w <= max(10, width) and 10 <= h <= max(10, height)
    assert -w / 2 <= x <= width and -h / 2 <= y <= height


def test_box_partly_outside_the_frame(model) -> None:
    frame = textured_frame(240, 320, seed=6)
    tracker = SiamAPNTracker(model)
    tracker.init(frame, (-20, 200, 50, 60))
    for _ in range(3):
        result = tracker.update(frame)
        assert all(math.isfinite(v) for v in result.box_xywh)


@pytest.mark.parametrize(
    "box",
    [
        (10, 10, 0, 20),
        (10, 10, 20, -1),
        (10, float("nan"), 20, 20),
        (500, 10, 20, 20),
        (-50, 10, 20, 20),
        (1, 2, 3),
        "a,b,c,d",
    ],
)
def test_degenerate_box_is_a_value_error(model, box) -> None:
    tracker = SiamAPNTracker(model)
    with pytest.raises(ValueError, match="box"):
        tracker.init(textured_frame(100, 200, seed=0), box)


@pytest.mark.parametrize(
    "frame",
    [
        np.zeros((50, 60), np.uint8),
        np.zeros((50, 60, 4), np.uint8),
        np.zeros((50, 60, 3), np.float32),
        np.zeros((0, 60, 3), np.uint8),
        [[0, 0, 0]],
    ],
    ids=["gray", "bgra", "float", "empty", "list"],
)
def test_bad_frame_is_a_value_error(model, frame) -> None:
    tracker = SiamAPNTracker(model)
    with pytest.raises(ValueError, match="frame"):
        tracker.init(frame, (1, 1, 10, 10))
    tracker.init(textured_frame(100, 200, seed=0), (10, 10, 30, 30))
    with pytest.raises(ValueError, match="frame"):
        tracker.update(frame)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_without_cuda_is_a_value_error(model) -> None:
    with pytest.raises(ValueError, match="CUDA"):
        SiamAPNTracker(model, device="cuda")


def test_fp16_on_cpu_is_a_value_error(model) -> None:
    with pytest.raises(ValueError, match="fp16"):
        SiamAPNTracker(model, TrackerConfig(precision="fp16"))


def test_update_before_init_is_refused(model) -> None:
    with pytest.raises(NotInitialisedError):
        SiamAPNTracker(model).update(textured_frame(100, 100, seed=0))


def test_bad_config_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="precision"):
        TrackerConfig(precision="int8")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="window_influence"):
        TrackerConfig(window_influence=1.5)
    with pytest.raises(ValueError, match="multiple"):
        TrackerConfig(instance_size_px=290)


def test_template_is_computed_once_per_target(model, monkeypatch) -> None:
    tracker = SiamAPNTracker(model)
    calls = []
    net = tracker._model.net
    original = net.grader.template_kernel
    monkeypatch.setattr(net.grader, "template_kernel", lambda z: calls.append(1) or original(z))
    frame = textured_frame(120, 160, seed=2)
    tracker.init(frame, (40, 30, 30, 30))
    for _ in range(3):
        tracker.update(frame)
    assert len(calls) == 1
