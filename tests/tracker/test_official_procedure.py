"""The fp32 tracker reproduces the official per-frame procedure box for box."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tracker.helpers import moving_sequence, trained_like_model
from tests.tracker.official_reference import OfficialReference
from tracker import SiamAPNTracker, TrackerConfig

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_official_procedure")


@pytest.fixture(scope="module")
def model():
    return trained_like_model(seed=3)


def test_fp32_matches_official_procedure_over_a_sequence_with_padding(model) -> None:
    frames, box = moving_sequence(21, seed=5)  # init + 20 tracked frames
    ours = SiamAPNTracker(model, TrackerConfig(precision="fp32"))
    reference = OfficialReference(model)
    ours.init(frames[0], box)
    reference.init(frames[0], box)
    moved = 0.0
    for frame in frames[1:]:
        expected, expected_score = reference.track(frame)
        got = ours.update(frame)
        np.testing.assert_allclose(got.box_xywh, expected, atol=0.01, rtol=0)
        assert got.score == pytest.approx(expected_score, abs=1e-4)
        moved = max(moved, abs(got.box_xywh[0] - box[0]), abs(got.box_xywh[2] - box[2]))
    # The boxes must actually change, otherwise agreement would prove nothing.
    assert moved > 1.0
