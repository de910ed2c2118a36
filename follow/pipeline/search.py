"""Where in the frame to look for a lost target: the supervisor's prediction, projected.

Used by ``follow.pipeline.step.FollowStep.tick``, which the live app and the replay both
run, so that a replay sends its tracker where the flight's was sent.
"""

from __future__ import annotations

from follow.core.geometry import CameraMount
from follow.core.types import Telemetry
from follow.estimation.estimator import TargetEstimator
from follow.safety.supervisor import SafetySupervisor

__all__ = ["lost_target_pixel"]


def lost_target_pixel(
    supervisor: SafetySupervisor,
    estimator: TargetEstimator,
    now_s: float,
    telemetry: Telemetry,
    frame_size_px: tuple[int, int],
    mount: CameraMount | None = None,
) -> tuple[float, float] | None:
    """The pixel (x, y) of a ``frame_size_px`` frame taken with ``mount`` (None: the
    camera's own) where the lost target should be now, or None: not LOST, nothing to
    search for (``SafetySupervisor.search_point``), or the prediction is out of the
    frame."""
    point = supervisor.search_point(now_s)
    if point is None:
        return None
    return estimator.pixel_of(point[0], point[1], telemetry, frame_size_px, mount)
