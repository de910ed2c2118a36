"""The mobile SiamAPN: NanoTrack's backbone loaded key for key and equal to NanoTrack's own
graph, every SiamAPN stage on it, its geometry, and the constants its checkpoint carries."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import tracker
from tracker import CheckpointError, SiamAPN, SiamAPNConfig, TrackerConfig
from tracker.checkpoint import load_backbone_weights, load_siamapn, save_checkpoint
from tracker.models.mobilenet import NanoTrackBackbone

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
NANOTRACK = SHARED / "models" / "nanotrack"
needs_nanotrack = pytest.mark.skipif(not NANOTRACK.is_dir(), reason="shared/models absent")
MOBILE = SiamAPNConfig(backbone="nanotrack_v2", apn_channels=64, head_channels=64)


@needs_nanotrack
@pytest.mark.parametrize(
    ("version", "graph"),
    [("v2", "v2/nanotrack_backbone_sim.onnx"), ("v3", "v3/nanotrack_backbone.onnx")],
)
def test_backbone_loads_nanotrack_keys_strictly_and_equals_its_graph(
    version: str, graph: str
) -> None:
    ort = pytest.importorskip("onnxruntime")
    backbone = NanoTrackBackbone(version).eval()
    loaded = load_backbone_weights(backbone, NANOTRACK / version / f"nanotrack{version}.pth")
    assert loaded == len(backbone.state_dict())  # every tensor, BatchNorm counters included
    x = torch.rand(1, 3, 255, 255, generator=torch.Generator().manual_seed(0)) * 255
    with torch.no_grad():
        shallow, deep = backbone(x)
    session = ort.InferenceSession(str(NANOTRACK / graph), providers=["CPUExecutionProvider"])
    (reference,) = session.run(None, {"input": x.numpy()})
    np.testing.assert_allclose(deep.numpy(), reference, atol=2e-4, rtol=1e-4)
    assert shallow.shape == (1, 40, 16, 16)  # block 6: the end of the 40-channel stage


@needs_nanotrack
def test_backbone_of_the_other_version_is_refused_by_name(tmp_path: Path) -> None:
    backbone = NanoTrackBackbone("v2")
    with pytest.raises(CheckpointError, match=r"unexpected .*features\.9"):
        load_backbone_weights(backbone, NANOTRACK / "v3" / "nanotrackv3.pth")


def test_every_siamapn_stage_runs_on_the_mobile_maps() -> None:
    torch.manual_seed(0)
    model = SiamAPN(MOBILE).eval()
    with torch.inference_mode():
        template = model.template(torch.rand(2, 3, 127, 127) * 255)
        out = model.track(torch.rand(2, 3, 255, 255) * 255, template)
    assert template.z4.shape == (2, 40, 8, 8) and template.z5.shape == (2, 48, 8, 8)
    assert template.apn_kernel.shape == (2, 64, 6, 6)
    assert template.head_kernel.shape == (2, 64, 6, 6)
    for name, channels in (("cls1", 2), ("cls2", 2), ("cls3", 1), ("loc", 4), ("shape", 4)):
        assert getattr(out, name).shape == (2, channels, 11, 11), name
    config = TrackerConfig.for_model(model)
    assert config.score_size == 11 and config.stride_px == 16
    assert config.shape_scale_px == 127.0 and config.instance_size_px == 255


def test_maps_given_to_forward_skip_the_backbone_with_the_same_result() -> None:
    torch.manual_seed(1)
    model = SiamAPN(MOBILE).eval()
    z, x = torch.rand(1, 3, 127, 127) * 255, torch.rand(1, 3, 255, 255) * 255
    with torch.no_grad():
        plain = model(z, x)
        shared = model(z, x, (model.backbone(z), model.backbone(x)))
    torch.testing.assert_close(plain.cls1, shared.cls1)
    torch.testing.assert_close(plain.shape, shared.shape)


def test_checkpoint_carries_the_tuned_constants_to_the_tracker(tmp_path: Path) -> None:
    torch.manual_seed(2)
    model = SiamAPN(MOBILE)
    model.inference_defaults = {"penalty_k": 0.11, "lost_score_threshold": 0.41}
    path = tmp_path / "mobile.pt"
    save_checkpoint(path, model, {"note": "test"})
    loaded = load_siamapn(path)
    assert loaded.config == MOBILE
    config = TrackerConfig.for_model(loaded, lost_score_threshold=0.5)
    assert config.penalty_k == 0.11 and config.lost_score_threshold == 0.5  # override wins
    assert tracker.SiamAPNTracker(loaded).config.lost_score_threshold == 0.41
    from tracker.weights import inference_defaults

    assert inference_defaults(path)["penalty_k"] == 0.11


def test_a_config_for_another_network_is_refused() -> None:
    model = SiamAPN(MOBILE)
    with pytest.raises(ValueError, match="stride_px 8"):
        tracker.SiamAPNTracker(model, TrackerConfig())


def test_mobile_widths_must_suit_the_group_norms() -> None:
    with pytest.raises(ValueError, match="multiple of 32"):
        SiamAPNConfig(backbone="nanotrack_v2", apn_channels=48, head_channels=64)
    with pytest.raises(ValueError, match="unknown backbone"):
        SiamAPNConfig(backbone="resnet50")
