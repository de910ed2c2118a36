"""Step-by-step agreement of two trackers (e.g. a reduced-precision mode against fp32).

Both trackers start on the same first frame and box. Before every frame the candidate is
put into the reference tracker's state, so each comparison is a single step from the same
state and differences do not compound along the trajectory.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from tracker.siamapn_tracker import SiamAPNTracker

__all__ = ["box_iou", "stepwise_iou"]


def box_iou(a: Sequence[float], b: Sequence[float]) -> float:
    """Intersection over union of two x, y, w, h boxes (0 when either is empty)."""
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return float(inter / union) if union > 0 else 0.0


def stepwise_iou(
    reference: SiamAPNTracker,
    candidate: SiamAPNTracker,
    frames: Iterable[np.ndarray],
    box_xywh: Sequence[float],
) -> list[float]:
    """IoU of the candidate's box with the reference's box on every frame after the first."""
    iterator = iter(frames)
    first = next(iterator)
    reference.init(first, box_xywh)
    candidate.init(first, box_xywh)
    ious = []
    for frame in iterator:
        state = reference.state
        assert state is not None
        candidate.restore(state)
        ious.append(box_iou(reference.update(frame).box_xywh, candidate.update(frame).box_xywh))
    return ious
