"""A real-trained teacher for training only: NanoTrack v2's classification response.

NanoTrack v2 (Apache-2.0; ``../shared/models/nanotrack/v2``, the ONNX pair OpenCV's
``TrackerNano`` loads) is a Siamese tracker trained on real footage. For each training
pair it runs on the same template (127 px) and the same search crop (resized to its 255
px input: the same field of view), and its foreground probability map (16 x 16, stride
16, cell ``j`` at ``16 j - 1`` px of the 255 crop) is sampled bilinearly at SiamAPN's
score-map cells. SiamAPN's cls1 and cls2 foreground probabilities are pulled toward it
with a soft binary cross-entropy (:func:`distillation_loss`), beside the usual hard labels.

It runs through OpenCV's DNN module (onnxruntime refuses the graph's fixed 255 input for
the 127 template), on BGR pixels 0..255 as NanoTrack expects, never at run time: the
shipped weights are SiamAPN's alone.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from tracker.train.errors import TrainError

__all__ = ["NanoTrackTeacher", "distillation_loss"]

_BACKBONE = "nanotrack_backbone_sim.onnx"
_HEAD = "nanotrack_head_sim.onnx"
_INPUT_PX = 255
_STRIDE_PX = 16
_SIZE = 16


class NanoTrackTeacher:
    """NanoTrack v2's foreground probability at a score grid's cell centres."""

    def __init__(self, model_dir: Path, cell_centres_px: np.ndarray, search_px: int) -> None:
        backbone, head = Path(model_dir) / _BACKBONE, Path(model_dir) / _HEAD
        for path in (backbone, head):
            if not path.is_file():
                raise TrainError(f"{path}: NanoTrack v2 teacher graph not found")
        cv2.setNumThreads(1)  # the training process's cores belong to torch
        self._backbone = cv2.dnn.readNetFromONNX(str(backbone))
        self._head = cv2.dnn.readNetFromONNX(str(head))
        self._outputs = self._head.getUnconnectedOutLayersNames()
        # Student cell centre (search-crop px) -> fractional teacher cell index.
        scale = _INPUT_PX / search_px
        u = (np.asarray(cell_centres_px, dtype=np.float64) + 0.5) * scale - 0.5
        self._index = np.clip((u + 1.0) / _STRIDE_PX, 0.0, _SIZE - 1.0)

    def _features(self, image_chw: np.ndarray) -> np.ndarray:
        self._backbone.setInput(np.ascontiguousarray(image_chw[None], dtype=np.float32))
        return np.asarray(self._backbone.forward())

    def response(self, template_chw: np.ndarray, search_chw: np.ndarray) -> np.ndarray:
        """The teacher's 16 x 16 foreground probability for one pair (BGR 0..255 crops)."""
        search = cv2.resize(
            np.ascontiguousarray(search_chw.transpose(1, 2, 0)),
            (_INPUT_PX, _INPUT_PX),
            interpolation=cv2.INTER_LINEAR,
        ).transpose(2, 0, 1)
        self._head.setInput(self._features(template_chw), "input1")
        self._head.setInput(self._features(search), "input2")
        cls = np.asarray(self._head.forward(self._outputs)[0][0], dtype=np.float64)
        e = np.exp(cls - cls.max(axis=0))
        return e[1] / e.sum(axis=0)

    def at_cells(self, response: np.ndarray) -> np.ndarray:
        """A 16 x 16 response sampled bilinearly at the student's cells ``(S, S)``."""
        i = self._index
        lo = np.floor(i).astype(int)
        hi = np.minimum(lo + 1, _SIZE - 1)
        w = i - lo
        rows = response[lo] * (1 - w)[:, None] + response[hi] * w[:, None]
        return rows[:, lo] * (1 - w)[None, :] + rows[:, hi] * w[None, :]

    def __call__(self, template: torch.Tensor, search: torch.Tensor) -> torch.Tensor:
        """Teacher probabilities ``(B, S, S)`` for a batch of crops ``(B, 3, H, W)``."""
        t = template.detach().cpu().numpy()
        s = search.detach().cpu().numpy()
        maps = [self.at_cells(self.response(t[k], s[k])) for k in range(t.shape[0])]
        return torch.from_numpy(np.stack(maps).astype(np.float32))


def distillation_loss(logits: torch.Tensor, teacher_fg: torch.Tensor) -> torch.Tensor:
    """Soft binary cross-entropy of ``(B, 2, S, S)`` logits against ``(B, S, S)`` targets."""
    log_p = torch.log_softmax(logits.float(), dim=1)
    p = teacher_fg.to(logits.device).clamp(0.0, 1.0)
    return -(p * log_p[:, 1] + (1.0 - p) * log_p[:, 0]).mean()
