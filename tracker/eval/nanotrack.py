"""NanoTrack v2 through OpenCV's ``TrackerNano``: a baseline, and an app backend to compare.

NanoTrack (Apache-2.0) is a lightweight Siamese tracker trained on real footage. OpenCV's
``TrackerNano`` loads its v2 ONNX pair (``nanotrack_backbone_sim.onnx`` and
``nanotrack_head_sim.onnx``); the user gives their paths, nothing is downloaded.
"""

from __future__ import annotations

from pathlib import Path

import cv2

from tracker.errors import TrackerError
from tracker.eval.baselines import OpenCVTracker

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


class NanoTrackTracker(OpenCVTracker):
    """``cv2.TrackerNano`` as a :class:`tracker.Tracker`; ``lost`` when its score is low."""

    def __init__(
        self, backbone_onnx: str | Path, head_onnx: str | Path, lost_score: float = 0.3
    ) -> None:
        if not hasattr(cv2, "TrackerNano"):
            raise TrackerError(f"OpenCV {cv2.__version__} has no TrackerNano")
        for path in (backbone_onnx, head_onnx):
            if not Path(path).is_file():
                raise TrackerError(f"{path}: NanoTrack v2 graph not found")
        params = cv2.TrackerNano.Params()
        params.backbone = str(backbone_onnx)
        params.neckhead = str(head_onnx)
        self.lost_score = lost_score
        super().__init__("nanotrack", factory=lambda: cv2.TrackerNano.create(params))

    def _score(self, ok: bool) -> float:
        """NanoTrack's own score of the last update."""
        try:
            return float(self._impl.getTrackingScore()) if ok else 0.0
        except cv2.error:
            return 0.0

    def _lost(self, ok: bool, score: float) -> bool:
        return (not ok) or score < self.lost_score
