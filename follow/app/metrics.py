"""Figures of one flight: what ``summary.json`` reports and the trajectory plot draws."""

from __future__ import annotations

import math
import resource
import sys
from dataclasses import dataclass, field

import numpy as np

from follow.types import FollowState

__all__ = ["RunMetrics", "TrajectorySample", "peak_rss_mb"]


def peak_rss_mb() -> float:
    """Peak resident set size of this process in MiB."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


@dataclass(frozen=True)
class TrajectorySample:
    """Vehicle and (when known) target positions at one control tick."""

    t_s: float
    state: FollowState
    drone_ne_m: tuple[float, float]
    drone_height_m: float
    target_ne_m: tuple[float, float] | None
    distance_m: float | None
    centring_error_norm: float | None
    estimated_range_m: float | None = None


@dataclass
class RunMetrics:
    """Accumulates per-tick and per-frame figures; ``summary()`` reduces them."""

    follow_distance_m: float
    central_fraction: float = 0.30
    samples: list[TrajectorySample] = field(default_factory=list)
    setpoint_times_s: list[float] = field(default_factory=list)
    frame_to_setpoint_ms: list[float] = field(default_factory=list)
    frames_total: int = 0
    frames_target_visible: int = 0
    frames_in_centre: int = 0
    track_losses: int = 0
    state_log: list[tuple[float, FollowState]] = field(default_factory=list)

    def on_state(self, t_s: float, state: FollowState) -> None:
        """Record a state transition (for durations and loss counts)."""
        if self.state_log and state == FollowState.LOST and self.state_log[-1][1] != state:
            self.track_losses += 1
        self.state_log.append((t_s, state))

    def on_setpoint(self, t_s: float, frame_capture_s: float | None) -> None:
        """A motion setpoint went to the vehicle; ``frame_capture_s`` of the frame it used."""
        self.setpoint_times_s.append(t_s)
        if frame_capture_s is not None:
            self.frame_to_setpoint_ms.append((t_s - frame_capture_s) * 1000.0)

    def on_frame_truth(
        self,
        state: FollowState,
        box_xywh_px: tuple[float, float, float, float] | None,
        width_px: int,
        height_px: int,
    ) -> float | None:
        """Count a frame (while following) and return its normalised centring error."""
        if state not in (FollowState.FOLLOWING, FollowState.LOST):
            return None
        self.frames_total += 1
        if box_xywh_px is None:
            return None
        self.frames_target_visible += 1
        x, y, w, h = box_xywh_px
        ex = (x + w / 2.0 - width_px / 2.0) / width_px
        ey = (y + h / 2.0 - height_px / 2.0) / height_px
        half = self.central_fraction / 2.0
        if abs(ex) <= half and abs(ey) <= half:
            self.frames_in_centre += 1
        return math.hypot(ex, ey)

    def add_sample(self, sample: TrajectorySample) -> None:
        """Record one control-tick sample."""
        self.samples.append(sample)

    def state_durations_s(self, end_s: float) -> dict[str, float]:
        """Seconds spent in each state."""
        out: dict[str, float] = {s.value: 0.0 for s in FollowState}
        for (t0, s), (t1, _) in zip(
            self.state_log, [*self.state_log[1:], (end_s, None)], strict=True
        ):
            out[s.value] += max(0.0, t1 - t0)
        return out

    def summary(self, end_s: float) -> dict[str, object]:
        """The reduced figures (JSON-ready)."""
        following = [
            s for s in self.samples if s.state == FollowState.FOLLOWING and s.distance_m is not None
        ]
        dist_err = [s.distance_m - self.follow_distance_m for s in following if s.distance_m]
        gaps = np.diff(self.setpoint_times_s) if len(self.setpoint_times_s) > 1 else np.array([])
        span = (
            self.setpoint_times_s[-1] - self.setpoint_times_s[0]
            if len(self.setpoint_times_s) > 1
            else 0.0
        )
        lat = np.array(self.frame_to_setpoint_ms)
        return {
            "state_durations_s": self.state_durations_s(end_s),
            "track_losses": self.track_losses,
            "distance_error_rms_m": float(np.sqrt(np.mean(np.square(dist_err))))
            if dist_err
            else None,
            "frames_following": self.frames_total,
            "frames_target_visible": self.frames_target_visible,
            "target_in_central_30pct_share": self.frames_in_centre / self.frames_total
            if self.frames_total
            else None,
            "setpoints_sent": len(self.setpoint_times_s),
            "setpoint_rate_hz": (len(self.setpoint_times_s) - 1) / span if span > 0 else 0.0,
            "setpoint_largest_gap_ms": float(gaps.max() * 1000.0) if gaps.size else None,
            "frame_to_setpoint_latency_ms_p50": float(np.percentile(lat, 50)) if lat.size else None,
            "frame_to_setpoint_latency_ms_p95": float(np.percentile(lat, 95)) if lat.size else None,
            "peak_rss_mb": round(peak_rss_mb(), 1),
        }
