"""SiamAPN output shapes and size at the official 127/287 input sizes."""

from __future__ import annotations

import pytest
import torch

from tracker import build_siamapn

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_model_shapes")


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return build_siamapn().eval()


def test_parameter_count_matches_spec(model) -> None:
    assert sum(p.numel() for p in model.parameters()) == 15_149_005
    assert sum(p.numel() for p in model.backbone.parameters()) == 3_749_952
    assert sum(p.numel() for p in model.grader.parameters()) == 3_998_596
    assert sum(p.numel() for p in model.new.parameters()) == 7_400_457


def test_shapes_at_127_and_287(model) -> None:
    with torch.inference_mode():
        template = model.template(torch.rand(2, 3, 127, 127) * 255)
        x4, x5 = model.backbone(torch.rand(2, 3, 287, 287) * 255)
        out = model.track(torch.rand(2, 3, 287, 287) * 255, template)
    assert template.z4.shape == (2, 384, 8, 8)
    assert template.z5.shape == (2, 256, 6, 6)
    assert template.apn_kernel.shape == (2, 384, 6, 6)
    assert template.head_kernel.shape == (2, 256, 4, 4)
    assert x4.shape == (2, 384, 28, 28)
    assert x5.shape == (2, 256, 26, 26)
    assert out.cls1.shape == (2, 2, 21, 21)
    assert out.cls2.shape == (2, 2, 21, 21)
    assert out.cls3.shape == (2, 1, 21, 21)
    assert out.loc.shape == (2, 4, 21, 21)
    assert out.shape.shape == (2, 4, 21, 21)


def test_training_forward_has_gradients_and_layers_1_2_frozen(model) -> None:
    model.train()
    try:
        out = model(torch.rand(2, 3, 127, 127) * 255, torch.rand(2, 3, 287, 287) * 255)
        (out.cls1.sum() + out.loc.sum() + out.shape.sum()).backward()
    finally:
        model.eval()
    assert model.backbone.layer1[0].weight.grad is None
    assert model.backbone.layer2[0].weight.grad is None
    assert model.backbone.layer3[0].weight.grad is not None
    assert model.grader.conv2[0].weight.grad is not None
    assert model.new.add.weight.grad is not None
    model.zero_grad(set_to_none=True)


def test_batched_track_equals_single_samples(model) -> None:
    z = torch.rand(2, 3, 127, 127) * 255
    x = torch.rand(2, 3, 287, 287) * 255
    with torch.inference_mode():
        both = model.track(x, model.template(z))
        second = model.track(x[1:], model.template(z[1:]))
    torch.testing.assert_close(both.loc[1:], second.loc, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(both.shape[1:], second.shape, rtol=1e-4, atol=1e-3)
