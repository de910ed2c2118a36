"""The oracle tracker: the sim's ground-truth box, with configurable noise, latency and
dropouts. It proves control and safety without trained weights, and refuses to run on
anything but the sim camera (it needs the renderer's truth for every frame)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from follow.core.types import Frame

__all__ = ["OracleResult", "OracleSettings", "OracleTracker", "TruthLike", "box_iou"]


class TruthLike(Protocol):
    """The part of the renderer's ground truth the oracle reads."""

    box_xywh_px: tuple[float, float, float, float] | None
    visible_fraction: float


@dataclass(frozen=True)
class OracleSettings:
    """Noise, latency and dropouts of the oracle."""

    noise_px: float = 1.0
    size_noise_frac: float = 0.02
    latency_ms: float = 0.0
    dropout_prob: float = 0.0
    dropout_frames: int = 5
    min_visible_fraction: float = 0.3
    score: float = 0.9
    seed: int = 0


@dataclass(frozen=True)
class OracleResult:
    """Same fields as ``tracker.TrackResult``."""

    box_xywh: tuple[float, float, float, float]
    score: float
    lost: bool


def box_iou(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    """Intersection over union of two ``x, y, w, h`` boxes.

    The same as ``tracker.agreement.box_iou``, kept here so that oracle-only runs never
    import the tracker package (and torch with it).
    """
    ax1, ay1, bx1, by1 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    iw = max(0.0, min(ax1, bx1) - max(a[0], b[0]))
    ih = max(0.0, min(ay1, by1) - max(a[1], b[1]))
    inter = iw * ih
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0.0 else 0.0


class OracleTracker:
    """A tracker that reads the truth of each frame from ``truth_of(frame_index)``."""

    def __init__(
        self,
        truth_of: Callable[[int], TruthLike | None],
        settings: OracleSettings | None = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self._truth_of = truth_of
        self.settings = settings or OracleSettings()
        self._rng = np.random.default_rng(self.settings.seed)
        self._sleep = sleep
        self._dropout_left = 0
        self._last_box: tuple[float, float, float, float] | None = None

    def init(self, frame: Frame, box_xywh_px: tuple[float, float, float, float]) -> None:
        """Accept the selection only if it lies on the sim target in this frame."""
        truth = self._truth_of(frame.index)
        if truth is None:
            raise ValueError("oracle tracker: no ground truth for this frame (sim camera only)")
        if truth.box_xywh_px is None:
            raise ValueError("oracle tracker: the target is not visible in the selected frame")
        x, y, w, h = box_xywh_px
        tx, ty, tw, th = truth.box_xywh_px
        cx, cy = x + w / 2.0, y + h / 2.0
        centre_inside = tx <= cx <= tx + tw and ty <= cy <= ty + th
        if box_iou(box_xywh_px, truth.box_xywh_px) < 0.2 and not centre_inside:
            raise ValueError("oracle tracker: the selected box is not on the target")
        self._last_box = truth.box_xywh_px
        self._dropout_left = 0

    def update(self, frame: Frame) -> OracleResult:
        """The truth box of this frame, perturbed; lost while hidden or in a dropout."""
        s = self.settings
        if s.latency_ms > 0.0:
            self._sleep(s.latency_ms / 1000.0)
        truth = self._truth_of(frame.index)
        last = self._last_box or (0.0, 0.0, 0.0, 0.0)
        if self._dropout_left > 0:
            self._dropout_left -= 1
            return OracleResult(last, 0.0, True)
        if s.dropout_prob > 0.0 and self._rng.random() < s.dropout_prob:
            self._dropout_left = max(0, s.dropout_frames - 1)
            return OracleResult(last, 0.0, True)
        if (
            truth is None
            or truth.box_xywh_px is None
            or truth.visible_fraction < s.min_visible_fraction
        ):
            return OracleResult(last, 0.0, True)
        x, y, w, h = truth.box_xywh_px
        dx, dy = self._rng.normal(0.0, s.noise_px, size=2)
        sw, sh = 1.0 + self._rng.normal(0.0, s.size_noise_frac, size=2)
        nw, nh = max(1.0, w * sw), max(1.0, h * sh)
        box = (x + w / 2.0 + dx - nw / 2.0, y + h / 2.0 + dy - nh / 2.0, nw, nh)
        self._last_box = box
        return OracleResult(box, s.score, False)
