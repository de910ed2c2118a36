"""The prepacked search branch computes what the module graph computes."""

from __future__ import annotations

import copy

import pytest
import torch

from tests.tracker.helpers import moving_sequence, trained_like_model
from tracker import SiamAPNTracker, TrackerConfig
from tracker.agreement import stepwise_iou
from tracker.inference import InferenceModel, cpu_supports_bf16, fold_batchnorm
from tracker.packed_graph import PackedSiamAPN, packed_convolution_available

pytestmark = pytest.mark.skipif(
    not packed_convolution_available(), reason="no oneDNN fused convolutions in this build"
)

HEADS = ("cls1", "cls2", "cls3", "loc", "shape")


def _folded_fp32(seed: int) -> torch.nn.Module:
    net = fold_batchnorm(trained_like_model(seed=seed).eval())
    return net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]


def test_rewritten_graph_matches_the_modules_in_fp32() -> None:
    """Fused ReLUs, the transposed conv as a conv and the towers side by side are exact."""
    net = _folded_fp32(seed=4)
    packed = PackedSiamAPN(net)
    generator = torch.Generator().manual_seed(1)
    z = (torch.rand(1, 3, 127, 127, generator=generator) * 255).contiguous(
        memory_format=torch.channels_last
    )
    x = (torch.rand(1, 3, 287, 287, generator=generator) * 255).contiguous(
        memory_format=torch.channels_last
    )
    with torch.inference_mode():
        template = net.template(z)
        want = net.track(x, template)
        got = packed.track(x, template)
    for name in HEADS:
        a, b = getattr(want, name), getattr(got, name)
        assert b.shape == a.shape, name
        torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-4 * float(a.abs().max()))
    # The five head maps are distinct slices of one conv: a mix-up would not pass above.
    assert not torch.allclose(got.cls1, got.cls2)


def test_packing_refuses_a_network_with_batchnorm() -> None:
    with pytest.raises(ValueError, match="BatchNorm"):
        PackedSiamAPN(trained_like_model(seed=0).eval())


def test_packing_refuses_a_network_in_training_mode() -> None:
    net = fold_batchnorm(trained_like_model(seed=0).eval()).train()
    with pytest.raises(ValueError, match="eval"):
        PackedSiamAPN(net)


def test_fp32_never_runs_the_packed_graph() -> None:
    model = trained_like_model(seed=0)
    assert not InferenceModel(copy.deepcopy(model), "fp32", torch.device("cpu")).packed


@pytest.mark.skipif(not cpu_supports_bf16(), reason="CPU has no native bf16")
def test_packed_bf16_tracker_steps_as_the_plain_bf16_tracker() -> None:
    """Step by step from the same state (bf16 rounds differently in the GroupNorms)."""
    model = trained_like_model(seed=0)
    frames, box = moving_sequence(12, seed=3)
    plain = SiamAPNTracker(model, TrackerConfig(precision="bf16", packed_graph=False))
    packed = SiamAPNTracker(model, TrackerConfig(precision="bf16"))
    assert packed._model.packed and not plain._model.packed
    ious = stepwise_iou(plain, packed, frames, box)
    assert len(ious) == len(frames) - 1
    assert min(ious) >= 0.95, ious


def test_the_app_config_reaches_the_tracker() -> None:
    from follow.config import SiamAPNTrackerConfig
    from follow.tracking.backends import siamapn_overrides

    on = siamapn_overrides(SiamAPNTrackerConfig(precision="bf16", lost_score=0.3))
    off = siamapn_overrides(
        SiamAPNTrackerConfig(precision="bf16", packed_graph=False, lost_score=0.3)
    )
    assert on.get("packed_graph", True) and on["precision"] == "bf16"
    assert not off["packed_graph"] and off["precision"] == "bf16"
