"""NanoTrack v2 through OpenCV's ``TrackerNano``: a baseline, and an app backend to compare.

NanoTrack (Apache-2.0) is a lightweight Siamese tracker trained on real footage. OpenCV's
``TrackerNano`` loads its v2 ONNX pair (``nanotrack_backbone_sim.onnx`` and
``nanotrack_head_sim.onnx``); the user gives their paths, nothing is downloaded.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tracker.errors import TrackerError
from tracker.types import TrackResult

__all__ = ["BACKBONE_ONNX", "HEAD_ONNX", "NanoTrackTracker", "nanotrack_paths"]

BACKBONE_ONNX = "nanotrack_backbone_sim.onnx"
HEAD_ONNX = "nanotrack_head_sim.onnx"


def nanotrack_paths(model_dir: str | Path) -> tuple[Path, Path]:
    """The backbone and head ONNX files of a NanoTrack v2 folder; missing ones are an error."""
    folder = Path(model_dir).expanduser()
    paths = (folder / BACKBONE_ONNX, folder / HEAD_ONNX)
    for path in paths:
        if not path.is_file():
            raise TrackerError(f"{path}: NanoTrack v2 graph not found (give its folder)")
    return paths


class NanoTrackTracker:
    """``cv2.TrackerNano`` as a :class:`tracker.Tracker`; ``lost`` when its score is low."""

    def __init__(
        self, backbone_onnx: str | Path, head_onnx: str | Path, lost_score: float = 0.3
    ) -> None:
        if not hasattr(cv2, "TrackerNano"):
            raise TrackerError(f"OpenCV {cv2.__version__} has no TrackerNano")
        for path in (backbone_onnx, head_onnx):
            if not Path(path).is_file():
                raise TrackerError(f"{path}: NanoTrack v2 graph not found")
        self._params = cv2.TrackerNano.Params()
        self._params.backbone = str(backbone_onnx)
        self._params.neckhead = str(head_onnx)
        self.lost_score = lost_score
        self._impl: Any = None
        self._box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def init(self, frame_bgr: np.ndarray, box_xywh: Sequence[float]) -> None:
        """Start on ``box_xywh`` (pixels, rounded as OpenCV requires)."""
        x, y, w, h = (float(v) for v in box_xywh)
        try:
            self._impl = cv2.TrackerNano.create(self._params)
            self._impl.init(frame_bgr, (round(x), round(y), max(1, round(w)), max(1, round(h))))
        except cv2.error as exc:
            self._impl = None
            raise TrackerError(f"nanotrack: cannot start on box {box_xywh}: {exc}") from exc
        self._box = (x, y, w, h)

    def update(self, frame_bgr: np.ndarray) -> TrackResult:
        """Track into ``frame_bgr``; the score is NanoTrack's own."""
        if self._impl is None:
            raise TrackerError("nanotrack: update() before init()")
        try:
            ok, raw = self._impl.update(frame_bgr)
            score = float(self._impl.getTrackingScore())
        except cv2.error:
            ok, raw, score = False, self._box, 0.0
        if ok:
            x, y, w, h = (float(v) for v in raw)
            self._box = (x, y, w, h)
        lost = (not ok) or score < self.lost_score
        return TrackResult(box_xywh=self._box, score=score, lost=lost)
