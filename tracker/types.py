"""The tracker interface shared by every tracker (SiamAPN, baselines, the app's oracle)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["TrackResult", "Tracker"]


@dataclass(frozen=True)
class TrackResult:
    """One frame's tracking result.

    ``box_xywh``: top-left x, y, width, height in frame pixels; ``score``: the tracker's
    confidence on its own scale (for SiamAPN see :class:`tracker.TrackerConfig`);
    ``lost``: the tracker judges the target not found in this frame.
    """

    box_xywh: tuple[float, float, float, float]
    score: float
    lost: bool


@runtime_checkable
class Tracker(Protocol):
    """A single-object tracker: ``init`` on a first frame and box, then ``update`` per frame."""

    def init(self, frame_bgr: np.ndarray, box_xywh: tuple[float, float, float, float]) -> None:
        """Start tracking the target in ``box_xywh`` (pixels) of ``frame_bgr`` (HxWx3 uint8)."""
        ...

    def update(self, frame_bgr: np.ndarray) -> TrackResult:
        """Track the target into the next frame."""
        ...
