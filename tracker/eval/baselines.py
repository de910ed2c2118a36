"""OpenCV trackers (MIL, KCF, CSRT) behind the :class:`tracker.Tracker` interface.

MIL is in every OpenCV build (``cv2.TrackerMIL_create``). KCF and CSRT live in the
contrib build: ``opencv-contrib-python-headless`` replaces ``opencv-python-headless``
(both provide the ``cv2`` module, so only one may be installed; see docs/training.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import cv2
import numpy as np

from tracker.errors import TrackerError
from tracker.types import TrackResult

__all__ = [
    "BASELINES",
    "ContribTrackerMissingError",
    "OpenCVTracker",
    "available_baselines",
    "opencv_factory",
]

BASELINES = ("csrt", "kcf", "mil")
_CONTRIB = ("csrt", "kcf")
CONTRIB_FIX = (
    "pip uninstall -y opencv-python-headless opencv-contrib-python-headless && "
    'pip install "opencv-contrib-python-headless>=4.8" (see docs/training.md)'
)


class ContribTrackerMissingError(TrackerError, RuntimeError):
    """A contrib-only OpenCV tracker was asked for and this OpenCV build lacks it."""


def opencv_factory(kind: str) -> Callable[[], Any]:
    """The OpenCV constructor of ``kind`` (``csrt``, ``kcf`` or ``mil``)."""
    kind = kind.lower()
    if kind not in BASELINES:
        raise ValueError(f"unknown OpenCV tracker {kind!r} (choose from {list(BASELINES)})")
    name = f"Tracker{kind.upper()}_create"
    for namespace in (cv2, getattr(cv2, "legacy", None)):
        factory = getattr(namespace, name, None) if namespace is not None else None
        if factory is not None:
            return factory
    if kind in _CONTRIB:
        raise ContribTrackerMissingError(
            f"OpenCV {cv2.__version__} has no {kind.upper()} tracker: it is in the contrib "
            f"build. Swap the OpenCV package: {CONTRIB_FIX}"
        )
    raise ContribTrackerMissingError(f"OpenCV {cv2.__version__} has no {name}")


def available_baselines() -> list[str]:
    """The baselines this OpenCV build provides."""
    out = []
    for kind in BASELINES:
        try:
            opencv_factory(kind)
        except ContribTrackerMissingError:
            continue
        out.append(kind)
    return out


class OpenCVTracker:
    """An OpenCV tracker as a :class:`tracker.Tracker`; a failed update keeps the last box."""

    def __init__(self, kind: str, factory: Callable[[], Any] | None = None) -> None:
        self.kind = kind.lower()
        self._factory = factory or opencv_factory(self.kind)
        self._impl: Any = None
        self._box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def init(self, frame_bgr: np.ndarray, box_xywh: Sequence[float]) -> None:
        """Start on ``box_xywh`` (pixels; rounded to integers as OpenCV requires)."""
        x, y, w, h = (float(v) for v in box_xywh)
        self._impl = self._factory()
        try:
            self._impl.init(frame_bgr, (round(x), round(y), max(1, round(w)), max(1, round(h))))
        except cv2.error as exc:
            self._impl = None
            raise TrackerError(f"{self.kind}: cannot start on box {box_xywh}: {exc}") from exc
        self._box = (x, y, w, h)

    def update(self, frame_bgr: np.ndarray) -> TrackResult:
        """Track into ``frame_bgr``; ``lost`` (score 0) when OpenCV reports failure."""
        if self._impl is None:
            raise TrackerError(f"{self.kind}: update() before init()")
        try:
            ok, box = self._impl.update(frame_bgr)
        except cv2.error:  # OpenCV gives up on some boxes (e.g. pushed off the frame)
            ok, box = False, self._box
        if ok:
            x, y, w, h = (float(v) for v in box)
            self._box = (x, y, w, h)
        score = self._score(ok)
        return TrackResult(box_xywh=self._box, score=score, lost=self._lost(ok, score))

    def _score(self, ok: bool) -> float:
        """The score of the last update (these trackers report none: 1 or 0)."""
        return 1.0 if ok else 0.0

    def _lost(self, ok: bool, score: float) -> bool:
        """Whether the last update lost the target."""
        return not ok
