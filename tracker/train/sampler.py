"""Training pairs: a template and a search crop of the same target, with augmentation.

Pair ``i`` of epoch ``e`` is drawn from ``numpy.random.default_rng([seed, e, i])``, so
the data are a pure function of the seed, whatever the number of loader workers or
ranks and however often the run is resumed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from tracker.train.augment import PhotometricConfig, color_offset, domain_randomise, motion_blur
from tracker.train.crops import CropWindow, context_side_px, crop_window, transform_box
from tracker.train.datasets import VideoSequence
from tracker.train.errors import DatasetError

__all__ = ["PairSampler", "PairSource", "SamplerConfig", "TrainingPair"]

_REGION_TRIES = 6
_REGION_MIN_STD = 14.0  # grey levels: below this a region is too flat to be a target


@dataclass(frozen=True)
class SamplerConfig:
    """Crop sizes and the official augmentation (template and search)."""

    exemplar_size_px: int = 127
    search_size_px: int = 287
    context_amount: float = 0.5
    template_shift_px: float = 4.0
    template_scale: float = 0.05
    search_shift_px: float = 64.0
    search_scale: float = 0.18
    negative_prob: float = 0.05
    flip_prob: float = 0.0  # mirror template and search together (left-right)
    # A positive pair about a random region of the frame instead of its annotated target
    # (template and search from the same frame, the search augmented): many more kinds of
    # target than the sequences hold. Region sides: region_scale x the target's, each way.
    region_prob: float = 0.0
    region_scale: tuple[float, float] = (0.5, 2.0)
    context_patch_px: int = 511
    template_photometric: PhotometricConfig = field(
        default_factory=lambda: PhotometricConfig(blur_prob=0.0)
    )
    search_photometric: PhotometricConfig = field(default_factory=PhotometricConfig)


@dataclass(frozen=True)
class PairSource:
    """Sequences of one dataset, how often it is drawn and the frame gap allowed."""

    name: str
    sequences: tuple[VideoSequence, ...]
    weight: float = 1.0
    frame_range: int = 100


@dataclass(frozen=True)
class TrainingPair:
    """One sample: crops as float32 ``(3, H, W)`` BGR 0..255 and the search box corners."""

    template: np.ndarray
    search: np.ndarray
    search_box_xyxy_px: np.ndarray
    negative: bool


def _uniform(rng: np.random.Generator) -> float:
    return float(rng.uniform(-1.0, 1.0))


def _mirrored(
    template: np.ndarray, search: np.ndarray, box_xyxy_px: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both ``(3, H, W)`` crops mirrored left-right, and the search box with them.

    The pair is mirrored as one, so the template still matches the search target.
    """
    width = search.shape[2]
    x1, y1, x2, y2 = (float(v) for v in box_xyxy_px)
    box = np.array([width - 1 - x2, y1, width - 1 - x1, y2], dtype=np.float32)
    return (
        np.ascontiguousarray(template[:, :, ::-1]),
        np.ascontiguousarray(search[:, :, ::-1]),
        box,
    )


class PairSampler(Dataset[dict[str, torch.Tensor]]):
    """A map-style dataset of ``pairs_per_epoch`` pairs; call :meth:`set_epoch` each epoch."""

    def __init__(
        self,
        sources: list[PairSource],
        config: SamplerConfig,
        pairs_per_epoch: int,
        seed: int,
        teacher: Callable[[], Any] | None = None,
    ) -> None:
        usable = [s for s in sources if any(len(q.valid_indices) for q in s.sequences)]
        if not usable:
            raise DatasetError("no training source has a sequence with a valid box")
        self.sources = usable
        self.config = config
        self.pairs_per_epoch = pairs_per_epoch
        self.seed = seed
        self.epoch = 0
        # Built lazily in each loader worker (OpenCV's DNN nets do not pickle).
        self._teacher_factory = teacher
        self._teacher: Any = None
        weights = np.array([s.weight for s in usable], dtype=np.float64)
        self._source_p = weights / weights.sum()
        self._valid = [[q for q in s.sequences if len(q.valid_indices)] for s in usable]

    def set_epoch(self, epoch: int) -> None:
        """Select the epoch whose pairs ``__getitem__`` returns."""
        self.epoch = epoch

    def __len__(self) -> int:
        return self.pairs_per_epoch

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        pair = self.pair(self.epoch, index)
        item = {
            "template": torch.from_numpy(pair.template),
            "search": torch.from_numpy(pair.search),
            "box": torch.from_numpy(pair.search_box_xyxy_px),
            "negative": torch.tensor(pair.negative),
        }
        if self._teacher_factory is not None:  # the teacher's response, in the worker
            if self._teacher is None:
                self._teacher = self._teacher_factory()
            fg = self._teacher.at_cells(self._teacher.response(pair.template, pair.search))
            item["teacher_fg"] = torch.from_numpy(fg.astype(np.float32))
        return item

    def pair(self, epoch: int, index: int) -> TrainingPair:
        """Pair ``index`` of ``epoch`` (deterministic)."""
        rng = np.random.default_rng([self.seed, epoch, index])
        src = int(rng.choice(len(self.sources), p=self._source_p))
        seqs = self._valid[src]
        seq = seqs[int(rng.integers(len(seqs)))]
        valid = seq.valid_indices
        t_idx = int(valid[rng.integers(len(valid))])
        negative = bool(rng.random() < self.config.negative_prob)
        region = None
        if not negative and self.config.region_prob > 0 and rng.random() < self.config.region_prob:
            region = self._random_region(seq, t_idx, rng)
        if region is not None:
            s_seq, s_idx = seq, t_idx
        elif negative:
            other_src = int(rng.choice(len(self.sources), p=self._source_p))
            others = self._valid[other_src]
            s_seq = others[int(rng.integers(len(others)))]
            s_valid = s_seq.valid_indices
            s_idx = int(s_valid[rng.integers(len(s_valid))])
        else:
            s_seq = seq
            rng_frames = self.sources[src].frame_range
            near = valid[np.abs(valid - t_idx) <= rng_frames]
            s_idx = int(near[rng.integers(len(near))])
        cfg = self.config
        template, _ = self._crop(
            seq,
            t_idx,
            rng,
            cfg.exemplar_size_px,
            cfg.template_shift_px,
            cfg.template_scale,
            cfg.template_photometric,
            region,
        )
        search, box = self._crop(
            s_seq,
            s_idx,
            rng,
            cfg.search_size_px,
            cfg.search_shift_px,
            cfg.search_scale,
            cfg.search_photometric,
            region,
        )
        if cfg.flip_prob > 0 and rng.random() < cfg.flip_prob:
            template, search, box = _mirrored(template, search, box)
        return TrainingPair(template, search, box, negative)

    def _random_region(
        self, seq: VideoSequence, frame: int, rng: np.random.Generator
    ) -> tuple[float, float, float, float] | None:
        """A random box of the frame, sized like its target (``region_scale``), inside the
        frame and with texture (a flat patch, or a crop's padding, cannot be tracked), as
        x, y, w, h; None (the annotated target then) when no try finds one."""
        gray = cv2.imread(str(seq.frame_paths[frame]), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            return None
        height, width = gray.shape
        _, _, tw, th = (float(v) for v in seq.boxes_xywh_px[frame])
        lo, hi = (float(np.log(v)) for v in self.config.region_scale)
        for _ in range(_REGION_TRIES):
            w = max(8.0, min(tw * float(np.exp(rng.uniform(lo, hi))), 0.5 * width))
            h = max(8.0, min(th * float(np.exp(rng.uniform(lo, hi))), 0.5 * height))
            x = float(rng.uniform(0.0, max(width - w, 1.0)))
            y = float(rng.uniform(0.0, max(height - h, 1.0)))
            patch = gray[int(y) : int(y + h), int(x) : int(x + w)]
            if patch.size and float(patch.std()) >= _REGION_MIN_STD:
                return (x, y, w, h)
        return None

    def _crop(
        self,
        seq: VideoSequence,
        frame: int,
        rng: np.random.Generator,
        out_px: int,
        shift_px: float,
        scale: float,
        photometric: PhotometricConfig,
        region: tuple[float, float, float, float] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        path = seq.frame_paths[frame]
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise DatasetError(f"{path}: cannot read image")
        box = seq.boxes_xywh_px[frame] if region is None else region
        x, y, w, h = (float(v) for v in box)
        cfg = self.config
        unit = context_side_px(w, h, cfg.context_amount) / cfg.exemplar_size_px
        sx = out_px * (1.0 + _uniform(rng) * scale)
        sy = out_px * (1.0 + _uniform(rng) * scale)
        patch = cfg.context_patch_px
        sx, sy = min(sx, patch - 1), min(sy, patch - 1)
        dx = float(np.clip(_uniform(rng) * shift_px, -(patch - sx) / 2, (patch - sx) / 2))
        dy = float(np.clip(_uniform(rng) * shift_px, -(patch - sy) / 2, (patch - sy) / 2))
        # Shifting the window by +d moves the target by -d in the crop.
        window = CropWindow(x + w / 2 + dx * unit, y + h / 2 + dy * unit, sx * unit, sy * unit)
        b, g, r, _ = cv2.mean(image)  # the frame's mean colour, as the tracker pads
        mean = (float(b), float(g), float(r))
        crop = crop_window(image, window, out_px, mean).astype(np.float32)
        crop = color_offset(crop, rng, photometric.color_std)
        crop = domain_randomise(crop, rng, photometric)
        if photometric.blur_prob > 0 and rng.random() < photometric.blur_prob:
            crop = motion_blur(crop, rng, photometric.blur_max_px)
        box = transform_box(np.array([x, y, x + w, y + h]), window, out_px)
        return np.ascontiguousarray(np.clip(crop, 0, 255).transpose(2, 0, 1)), box
