"""The run's figures: one trajectory sample per control tick, and the final summary with
its outputs (``summary.json``, ``trajectory.png``).

Both take narrow inputs (the metrics, the tick's values, the run's own facts), never the
app itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from follow.core.types import FollowState, Frame, Telemetry
from follow.outputs.metrics import RunMetrics, TrajectorySample
from follow.outputs.report import write_summary, write_trajectory_plot

__all__ = ["TrajectorySampler", "finish_summary"]


class TrajectorySampler:
    """Adds one trajectory sample per tick to ``metrics``; with ``truth_of`` (the sim
    camera's ground truth) also the true distance and, once per frame, the centring."""

    def __init__(self, metrics: RunMetrics, truth_of: Callable[[int], Any] | None = None):
        self.metrics = metrics
        self.truth_of = truth_of
        self._last_truth_frame: int | None = None

    def sample(
        self,
        t_rel_s: float,
        state: FollowState,
        tel: Telemetry,
        frame: Frame | None,
        estimated_range_m: float | None,
    ) -> None:
        """Record the tick at ``t_rel_s`` (seconds since the run started)."""
        truth = None
        if frame is not None and self.truth_of is not None:
            truth = self.truth_of(frame.index)
        target_ne = distance = centring = None
        if truth is not None:
            pos = truth.target_position_ned_m
            target_ne = (float(pos[0]), float(pos[1]))
            distance = math.hypot(target_ne[0] - tel.north_m, target_ne[1] - tel.east_m)
            if frame is not None and frame.index != self._last_truth_frame:
                self._last_truth_frame = frame.index
                centring = self.metrics.on_frame_truth(
                    state, truth.box_xywh_px, frame.width_px, frame.height_px
                )
        self.metrics.add_sample(
            TrajectorySample(
                t_s=t_rel_s,
                state=state,
                drone_ne_m=(tel.north_m, tel.east_m),
                drone_height_m=tel.height_m,
                target_ne_m=target_ne,
                distance_m=distance,
                centring_error_norm=centring,
                estimated_range_m=estimated_range_m,
                speed_m_s=math.hypot(tel.vel_north_m_s, tel.vel_east_m_s),
            )
        )


def finish_summary(
    metrics: RunMetrics,
    end_rel_s: float,
    run_facts: dict[str, Any],
    out_dir: Path | None,
) -> dict[str, Any]:
    """The metrics reduced, with the run's own facts (stop reason, config digest, tracker,
    faults, transitions, ...); written to ``out_dir`` (summary and plot) when given."""
    summary: dict[str, Any] = metrics.summary(end_rel_s)
    summary.update(run_facts)
    if out_dir is not None:
        write_summary(out_dir / "summary.json", summary)
        settle = metrics.settle_time_s
        engaged = metrics.engaged_s
        settle_at = None if settle is None or engaged is None else engaged + settle
        write_trajectory_plot(
            out_dir / "trajectory.png", metrics.samples, metrics.follow_distance_m, settle_at
        )
    return summary
