"""Post-processing with injected head outputs peaked at a chosen cell."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.tracker.helpers import textured_frame
from tracker import HeadOutputs, SiamAPNTracker, TrackerConfig, build_siamapn
from tracker.postprocess import decide_step, hanning_window

CELL = (12, 7)  # row i, column j
DELTA = (0.1, -0.2, 0.3, -0.1)


def _injected() -> dict[str, np.ndarray]:
    i, j = CELL
    cls = np.zeros((2, 21, 21))
    cls[0], cls[1] = 5.0, -5.0
    cls[0, i, j], cls[1, i, j] = -5.0, 5.0
    cls3 = np.zeros((1, 21, 21))
    cls3[0, i, j] = 1.5
    loc = np.zeros((4, 21, 21))
    loc[:, i, j] = DELTA
    return {
        "cls1": cls,
        "cls2": cls.copy(),
        "cls3": cls3,
        "loc": loc,
        "shape": np.full((4, 21, 21), 0.2),
    }


def _hand_decoded(centre, size, scale_z):
    """The chosen cell's box decoded by hand, then smoothed (frame pixels)."""
    i, j = CELL
    aw = ah = 2 * 0.2 * 143  # 57.2
    acx, acy = 8 * j - 80, 8 * i - 80  # D symmetric: no centre shift
    cx = DELTA[0] * aw + acx
    cy = DELTA[1] * ah + acy
    pw, ph = math.exp(DELTA[2]) * aw, math.exp(DELTA[3]) * ah
    p_fg = 1 / (1 + math.exp(-10))
    score = (1.18 * p_fg + 1.0 * p_fg + 1.0 * 1.5) / 3

    def padded(w, h):
        pad = (w + h) / 2
        return math.sqrt((w + pad) * (h + pad))

    def change(r):
        return max(r, 1 / (r + 1e-5))

    s_c = change(padded(pw, ph) / padded(size[0] * scale_z, size[1] * scale_z))
    r_c = change((size[0] / (size[1] + 1e-5)) / (pw / (ph + 1e-5)))
    penalty = math.exp(-(r_c * s_c - 1) * 0.08)
    lr = penalty * score * 0.302
    w = size[0] * (1 - lr) + pw / scale_z * lr
    h = size[1] * (1 - lr) + ph / scale_z * lr
    return (centre[0] + cx / scale_z, centre[1] + cy / scale_z), (w, h), score


def test_decide_step_returns_the_hand_decoded_box() -> None:
    config = TrackerConfig()
    centre, size = (300.0, 200.0), (60.0, 60.0)
    scale_z = 127 / math.sqrt(120 * 120)
    maps = _injected()
    decision = decide_step(
        **maps,
        centre_xy=centre,
        size_wh=size,
        scale_z=scale_z,
        config=config,
        window=hanning_window(21),
    )
    expected_centre, expected_size, expected_score = _hand_decoded(centre, size, scale_z)
    assert decision.best_index == CELL[0] * 21 + CELL[1]
    np.testing.assert_allclose(decision.centre_xy, expected_centre, atol=1e-9)
    np.testing.assert_allclose(decision.size_wh, expected_size, atol=1e-9)
    assert decision.score == pytest.approx(expected_score, abs=1e-12)


def test_tracker_applies_post_processing_to_network_outputs() -> None:
    tracker = SiamAPNTracker(build_siamapn(), TrackerConfig())
    frame = textured_frame(400, 600, seed=0)
    box = (270.5, 170.5, 60.0, 60.0)  # centre x + (w-1)/2 = 300, 200
    tracker.init(frame, box)
    maps = {k: torch.from_numpy(v[np.newaxis]).float() for k, v in _injected().items()}
    tracker._model.net.track = lambda x, template: HeadOutputs(**maps)  # type: ignore[method-assign]
    result = tracker.update(frame)
    expected_centre, expected_size, expected_score = _hand_decoded(
        (300.0, 200.0), (60.0, 60.0), 127 / math.sqrt(120 * 120)
    )
    w, h = expected_size
    expected_box = (expected_centre[0] - w / 2, expected_centre[1] - h / 2, w, h)
    np.testing.assert_allclose(result.box_xywh, expected_box, atol=1e-4)
    assert result.score == pytest.approx(expected_score, abs=1e-5)
    assert not result.lost


def test_window_is_zero_at_the_border_and_one_at_the_centre() -> None:
    window = hanning_window(21)
    assert window.shape == (441,)
    assert window[220] == pytest.approx(1.0)
    assert window[0] == 0.0 and window[440] == 0.0
