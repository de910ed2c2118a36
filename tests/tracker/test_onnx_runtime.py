"""ONNX export and the ONNX Runtime backend: its boxes against the torch path on the real
sequences (step-wise, from the same state), the app's runtime switch, and an export that
leaves the network as it found it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import tracker
from follow.cli import main
from follow.config import load_config
from tracker.agreement import stepwise_iou
from tracker.onnx_runtime import OnnxInferenceModel, export_onnx
from tracker.speed import count_macs
from tracker.train.datasets import read_otb_sequence
from tracker.weights import load_weights

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_onnx_runtime")


FRAMES = 25  # per sequence: the suite's share; docs/tracker.md has the full sequences


@pytest.fixture(scope="module")
def onnx_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("onnx")
    assert main(["export", "onnx", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dtb70_Surfing06", "uav123_10fps_person11", "uavdt_S1301"])
def test_onnx_boxes_agree_with_torch_on_real_sequences(
    onnx_dir: Path, shared_data: Path, name: str
) -> None:
    seq = read_otb_sequence(shared_data / "sot" / name)
    frames = [cv2.imread(str(p)) for p in seq.frame_paths[:FRAMES]]
    model = load_weights(None)
    inference = OnnxInferenceModel(onnx_dir)
    assert inference.inference_defaults == model.inference_defaults  # carried with the graphs
    config = tracker.TrackerConfig.for_model(model, precision="fp32")
    reference = tracker.SiamAPNTracker(model, config)
    candidate = tracker.SiamAPNTracker(None, config, inference=inference)
    ious = stepwise_iou(reference, candidate, frames, seq.boxes_xywh_px[0])
    assert float(np.mean(ious)) >= 0.95, ious


def test_the_app_config_selects_the_runtime(onnx_dir: Path) -> None:
    from follow.tracking.backends import SiamAPNFrameTracker

    config = load_config(None, ["tracker.runtime=onnxruntime", f"tracker.onnx_dir={onnx_dir}"])
    frame_tracker = SiamAPNFrameTracker(config.tracker)  # type: ignore[arg-type]
    assert isinstance(frame_tracker._tracker._model, OnnxInferenceModel)
    with pytest.raises(Exception, match="onnx_dir"):
        load_config(None, ["tracker.runtime=onnxruntime"])


def test_export_leaves_the_network_in_eval_mode_with_its_statistics(tmp_path: Path) -> None:
    model = load_weights(None)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    export_onnx(model, tmp_path)
    assert not any(m.training for m in model.modules())
    count_macs(model, instance_px=model.config.instance_size_px)  # runs the network
    after = model.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
