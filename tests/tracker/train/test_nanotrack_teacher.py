"""NanoTrack v2's head in PyTorch, the teacher that shares the student's backbone maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from tracker.models import SiamAPNConfig
from tracker.train.nanotrack_teacher import NanoTrackV2Head, TorchNanoTrackTeacher
from tracker.train.trainer import grid_for_search_size

SHARED = Path(__file__).resolve().parents[3].parent / "shared"
NANOTRACK_V2 = SHARED / "models" / "nanotrack" / "v2"
pytestmark = pytest.mark.skipif(not NANOTRACK_V2.is_dir(), reason="shared/models absent")
MOBILE = SiamAPNConfig(backbone="nanotrack_v2", apn_channels=64, head_channels=64)


def test_head_equals_nanotracks_own_graph() -> None:
    ort = pytest.importorskip("onnxruntime")
    head = NanoTrackV2Head.from_file(NANOTRACK_V2 / "nanotrackv2.pth")
    gen = torch.Generator().manual_seed(0)
    z, x = (
        torch.randn(1, 48, 8, 8, generator=gen) * 3,
        torch.randn(1, 48, 16, 16, generator=gen) * 3,
    )
    with torch.no_grad():
        cls, loc = head(z, x)
    graph = NANOTRACK_V2 / "nanotrack_head_sim.onnx"
    session = ort.InferenceSession(str(graph), providers=["CPUExecutionProvider"])
    ref_cls, ref_loc = session.run(None, {"input1": z.numpy(), "input2": x.numpy()})
    np.testing.assert_allclose(cls.numpy(), ref_cls, atol=1e-4)
    np.testing.assert_allclose(loc.numpy(), ref_loc, rtol=1e-4, atol=1e-3)


def test_student_cells_map_onto_the_teacher_grid() -> None:
    grid = grid_for_search_size(255, 127, MOBILE)
    assert (grid.size, grid.stride_px, grid.offset_px, grid.scale_px) == (11, 16, 47, 127.0)
    centres = grid.stride_px * np.arange(grid.size) + grid.offset_px
    teacher = TorchNanoTrackTeacher(NANOTRACK_V2 / "nanotrackv2.pth", centres, 255)
    prob = torch.zeros(1, 16, 16)
    prob[0, 8, 8] = 1.0  # teacher cell 8 sits at 127 px of its 255 crop: the centre
    sampled = teacher.at_cells(prob)[0]
    assert sampled.shape == (11, 11)
    assert divmod(int(sampled.argmax()), 11) == (5, 5)  # the student's centre cell


def test_teacher_refuses_maps_of_another_size() -> None:
    grid = grid_for_search_size(255, 127, MOBILE)
    centres = grid.stride_px * np.arange(grid.size) + grid.offset_px
    teacher = TorchNanoTrackTeacher(NANOTRACK_V2 / "nanotrackv2.pth", centres, 255)
    from tracker.train.errors import TrainError

    with pytest.raises(TrainError, match="16 x 16"):
        teacher(torch.zeros(1, 48, 8, 8), torch.zeros(1, 48, 18, 18))
