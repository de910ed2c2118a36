"""NanoTrack v2's head in PyTorch, as a teacher that shares the student's backbone maps.

The mobile SiamAPN's backbone is NanoTrack v2's, with the same weights while it is
frozen, so NanoTrack's own head can run on the very maps the student computes: the
teacher costs only its head (about 15 MMAC a pair), batched in the training process, with
no second backbone pass and no loader-worker work. The head is NanoTrack v2's (Apache-2.0,
``nanotrackv2.pth``, keys ``ban_head.*``): a pixel-wise correlation of the 8 x 8 template
map with the 16 x 16 search map, a channel gate, and two towers of depth-wise and
point-wise convs (ReLU6) ending in the 2-channel class logits and the 4 box distances.
``tests/tracker/train/test_nanotrack_teacher.py`` checks it against NanoTrack's own ONNX
graph.

Its foreground probability (16 x 16, cell ``j`` at ``16 j - 1`` px of the 255 crop, as
NanoTrack's tracker places its points) is sampled bilinearly at the student's cells, the
same mapping as :class:`tracker.train.teacher.NanoTrackTeacher` uses for the ONNX teacher.
Training only: the shipped weights are SiamAPN's alone.
"""

from __future__ import annotations

import os

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from tracker.checkpoint import extract_state_dict, load_checkpoint_file
from tracker.errors import CheckpointError
from tracker.train.errors import TrainError

__all__ = ["NanoTrackV2Head", "TorchNanoTrackTeacher"]

_CHANNELS = 48  # NanoTrack v2's backbone output
_TEMPLATE_CELLS = 64  # 8 x 8 template positions: the correlation's channels
_TOWER = 96
_TEACHER_SIZE = 16
_TEACHER_STRIDE_PX = 16
_TEACHER_INPUT_PX = 255


def _conv_bn(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 1), nn.BatchNorm2d(c_out))


class _ChannelGate(nn.Module):
    """Global mean, 1x1 conv, ReLU, 1x1 conv, sigmoid, multiply."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.fc1 = nn.Conv2d(channels, channels, 1)
        self.fc2 = nn.Conv2d(channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        gate = torch.sigmoid(self.fc2(F.relu(self.fc1(x.mean(dim=(2, 3), keepdim=True)))))
        return x * gate


class _PixelwiseCorrelation(nn.Module):
    """Every template position's feature vector dotted with every search position's."""

    def __init__(self) -> None:
        super().__init__()
        self.conv_kernel = _conv_bn(_CHANNELS, _CHANNELS)
        self.conv_search = _conv_bn(_CHANNELS, _CHANNELS)
        self.CA_layer = _ChannelGate(_TEMPLATE_CELLS)

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        k = self.conv_kernel(z).flatten(2)  # (B, C, 64)
        s = self.conv_search(x)
        b, c, h, w = s.shape
        corr = torch.bmm(k.transpose(1, 2), s.reshape(b, c, h * w))  # (B, 64, H*W)
        out: torch.Tensor = self.CA_layer(corr.reshape(b, -1, h, w))
        return out


def _tower() -> nn.Sequential:
    layers: list[nn.Module] = []
    width = _TEMPLATE_CELLS
    for _ in range(6):
        layers += [
            nn.Conv2d(width, width, 3, padding=1, groups=width, bias=False),
            nn.Conv2d(width, _TOWER, 1, bias=False),
            nn.BatchNorm2d(_TOWER),
            nn.ReLU6(inplace=True),
        ]
        width = _TOWER
    return nn.Sequential(*layers)


class NanoTrackV2Head(nn.Module):
    """NanoTrack v2's ``ban_head``: class logits (B, 2, 16, 16) and box distances."""

    def __init__(self) -> None:
        super().__init__()
        self.corr_pw_reg = _PixelwiseCorrelation()
        self.corr_pw_cls = _PixelwiseCorrelation()
        self.cls_pw_tower = _tower()
        self.bbox_pw_tower = _tower()
        self.cls_pred = nn.Sequential(nn.Conv2d(_TOWER, 2, 1))
        self.bbox_pred = nn.Sequential(nn.Conv2d(_TOWER, 4, 1))

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Class logits and (exponentiated) box distances for template and search maps."""
        cls = self.cls_pred(self.cls_pw_tower(self.corr_pw_cls(z, x)))
        loc = torch.exp(self.bbox_pred(self.bbox_pw_tower(self.corr_pw_reg(z, x))))
        return cls, loc

    def logits(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """The class logits only (the regression tower is skipped)."""
        out: torch.Tensor = self.cls_pred(self.cls_pw_tower(self.corr_pw_cls(z, x)))
        return out

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> NanoTrackV2Head:
        """The head of ``nanotrackv2.pth`` (its ``ban_head.*`` tensors, strictly), in eval mode."""
        try:
            state, _, _ = extract_state_dict(load_checkpoint_file(path))
        except CheckpointError as exc:
            raise TrainError(str(exc)) from exc
        prefix = "ban_head."
        head_state = {k.removeprefix(prefix): v for k, v in state.items() if k.startswith(prefix)}
        head = cls()
        try:
            head.load_state_dict(head_state, strict=True)
        except RuntimeError as exc:
            raise TrainError(f"{path}: not NanoTrack v2's head: {exc}") from exc
        return head.eval()


class TorchNanoTrackTeacher:
    """NanoTrack v2's foreground probability at the student's cells, from shared maps."""

    def __init__(
        self, weights: str | os.PathLike[str], cell_centres_px: np.ndarray, search_px: int
    ) -> None:
        self.head = NanoTrackV2Head.from_file(weights)
        for p in self.head.parameters():
            p.requires_grad = False
        # student cell centre (search-crop px) -> fractional teacher cell index
        scale = _TEACHER_INPUT_PX / search_px
        u = (np.asarray(cell_centres_px, dtype=np.float64) + 0.5) * scale - 0.5
        index = np.clip((u + 1.0) / _TEACHER_STRIDE_PX, 0.0, _TEACHER_SIZE - 1.0)
        self._index = torch.from_numpy(index).float()

    def to(self, device: torch.device) -> TorchNanoTrackTeacher:
        """Move the head to ``device``."""
        self.head.to(device)
        return self

    def at_cells(self, prob: torch.Tensor) -> torch.Tensor:
        """(B, 16, 16) probabilities sampled bilinearly at the student's (S, S) cells."""
        i = self._index.to(prob.device)
        lo = i.floor().long()
        hi = (lo + 1).clamp(max=_TEACHER_SIZE - 1)
        w = i - lo.float()
        rows = prob[:, lo] * (1 - w)[None, :, None] + prob[:, hi] * w[None, :, None]
        return rows[:, :, lo] * (1 - w)[None, None, :] + rows[:, :, hi] * w[None, None, :]

    @torch.no_grad()
    def __call__(self, template_deep: torch.Tensor, search_deep: torch.Tensor) -> torch.Tensor:
        """Teacher probabilities (B, S, S) from the deep backbone maps (48 channels)."""
        if search_deep.shape[-1] != _TEACHER_SIZE or template_deep.shape[-1] != 8:
            raise TrainError(
                "the NanoTrack v2 head teacher needs 8 x 8 template and 16 x 16 search maps "
                "(127 and 255 px crops on the nanotrack_v2 backbone)"
            )
        self.head.eval()
        logits = self.head.logits(template_deep.float(), search_deep.float())
        prob = torch.softmax(logits, dim=1)[:, 1]
        return self.at_cells(prob)
