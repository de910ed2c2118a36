"""The NanoTrack teacher: its response on a real pair, the mapping to SiamAPN's cells, the loss."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tracker.train.crops import CropWindow, crop_window
from tracker.train.datasets import read_crop511
from tracker.train.teacher import NanoTrackTeacher, distillation_loss
from tracker.train.trainer import grid_for_search_size

SHARED = Path(__file__).resolve().parents[3].parent / "shared"
NANOTRACK_V2 = SHARED / "models" / "nanotrack" / "v2"
TRAIN_SOT = SHARED / "data" / "train-sot"
pytestmark = pytest.mark.skipif(
    not (NANOTRACK_V2.is_dir() and TRAIN_SOT.is_dir()), reason="shared/ models or data absent"
)


def _teacher() -> NanoTrackTeacher:
    g = grid_for_search_size(287)
    return NanoTrackTeacher(NANOTRACK_V2, g.stride_px * np.arange(g.size) + g.offset_px, 287)


def test_teacher_cells_line_up_with_the_student_grid() -> None:
    teacher = _teacher()
    response = np.zeros((16, 16))
    response[8, 8] = 1.0  # teacher cell 8 sits at 127 px of its 255 crop: the centre
    sampled = teacher.at_cells(response)
    assert sampled.shape == (21, 21)
    assert np.unravel_index(sampled.argmax(), sampled.shape) == (10, 10)  # the 287 crop's centre


def test_teacher_finds_a_real_target_where_it_was_moved() -> None:
    seq = read_crop511(TRAIN_SOT, include=("otb_Bolt",))[0]
    first = cv2.imread(str(seq.frame_paths[0]))
    later = cv2.imread(str(seq.frame_paths[4]))
    template = crop_window(first, CropWindow(255, 255, 127, 127), 127, (0, 0, 0))
    # The search window moved 48 px right: the target sits 48 px left of the crop centre.
    search = crop_window(later, CropWindow(255 + 48, 255, 287, 287), 287, (0, 0, 0))
    t = torch.from_numpy(template.transpose(2, 0, 1)[None].astype(np.float32))
    s = torch.from_numpy(search.transpose(2, 0, 1)[None].astype(np.float32))
    fg = _teacher()(t, s)[0].numpy()
    row, col = np.unravel_index(fg.argmax(), fg.shape)
    assert fg.max() > 0.9 and abs(row - 10) <= 1 and abs(col - (10 - 6)) <= 1  # 48 px = 6 cells


def test_distillation_loss_is_least_at_the_teacher() -> None:
    target = torch.rand(2, 21, 21)
    logit = torch.log(target / (1 - target))
    matching = torch.stack([torch.zeros_like(logit), logit], dim=1)  # softmax fg == target
    other = torch.zeros_like(matching)
    assert distillation_loss(matching, target) < distillation_loss(other, target)
