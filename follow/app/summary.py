"""The run's figures: one trajectory sample per control tick, and the final summary with
its outputs (``summary.json``, ``trajectory.png``)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from follow.app.backends import weights_identity
from follow.app.metrics import TrajectorySample
from follow.app.report import write_summary, write_trajectory_plot
from follow.config import config_digest
from follow.types import Frame, Telemetry

if TYPE_CHECKING:
    from follow.app.runtime import FollowApp

__all__ = ["finish_summary", "sample_tick"]


def sample_tick(app: FollowApp, now: float, tel: Telemetry, frame: Frame | None) -> None:
    truth = None
    if frame is not None and hasattr(app.source, "truth_for"):
        truth = app.source.truth_for(frame.index)  # type: ignore[union-attr]
    target_ne = None
    distance = None
    centring = None
    if truth is not None:
        pos = truth.target_position_ned_m
        target_ne = (float(pos[0]), float(pos[1]))
        distance = math.hypot(target_ne[0] - tel.north_m, target_ne[1] - tel.east_m)
        if frame is not None and frame.index != app._last_truth_frame:
            app._last_truth_frame = frame.index
            centring = app.metrics.on_frame_truth(
                app.state, truth.box_xywh_px, frame.width_px, frame.height_px
            )
    app.metrics.add_sample(
        TrajectorySample(
            t_s=now - app._start_s,
            state=app.state,
            drone_ne_m=(tel.north_m, tel.east_m),
            drone_height_m=tel.height_m,
            target_ne_m=target_ne,
            distance_m=distance,
            centring_error_norm=centring,
            estimated_range_m=app.live.estimate.range_m if app.live.estimate else None,
        )
    )


def finish_summary(app: FollowApp) -> dict[str, Any]:
    end = app.clock() - app._start_s
    summary: dict[str, Any] = app.metrics.summary(end)
    stats = app.worker.stats() if app.worker else None
    summary.update(
        {
            "duration_s": round(end, 2),
            "stop_reason": app._stop_reason,
            "config_digest": config_digest(app.config),
            "config_version": app.config.version,
            "tracker": weights_identity(app.config.tracker),
            "tracker_fps": stats.fps if stats else None,
            "tracker_infer_ms_p50": stats.infer_ms_p50 if stats else None,
            "frames_pumped": app.pump.frames if app.pump else 0,
            "frames_skipped_by_tracker": stats.frames_skipped if stats else 0,
            "watchdog_trips": app.deadman.trips,
            "faults": list(app.faults),
            "fault_count": app.fault_count,
            "transitions": [
                {
                    "t_s": round(tr.t_s - app._start_s, 3),
                    "from": tr.from_state.value,
                    "to": tr.to_state.value,
                    "reason": tr.reason,
                }
                for tr in app.supervisor.transitions
            ],
        }
    )
    if app.recorder is not None:
        summary["recording"] = str(app.recorder.flight_dir)
    out = app.options.out_dir
    if out is not None:
        write_summary(out / "summary.json", summary)
        write_trajectory_plot(
            out / "trajectory.png",
            app.metrics.samples,
            app.config.controller.follow_distance_m,
        )
    return summary
