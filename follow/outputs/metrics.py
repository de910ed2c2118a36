"""Figures of one flight: what ``summary.json`` reports and the trajectory plot draws."""

from __future__ import annotations

import math
import resource
import sys
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np

from follow.core.types import FollowState

__all__ = ["DecimatedSeries", "RunMetrics", "TrajectorySample", "peak_rss_mb"]

T = TypeVar("T")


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
    speed_m_s: float | None = None  # the vehicle's horizontal ground speed


class DecimatedSeries(Generic[T]):
    """A list that keeps at most ``max_items``: when full it drops every other item and
    from then on keeps one item in two (then four, ...), so an hour of flight stays
    bounded and still spans the whole flight evenly."""

    def __init__(self, max_items: int) -> None:
        if max_items < 2:
            raise ValueError("max_items must be at least 2")
        self.max_items = max_items
        self.items: list[T] = []
        self.stride = 1
        self.seen = 0

    def append(self, item: T) -> None:
        """Offer one item (kept when it falls on the current stride)."""
        if self.seen % self.stride == 0:
            self.items.append(item)
            if len(self.items) >= self.max_items:
                del self.items[1::2]
                self.stride *= 2
        self.seen += 1

    def __len__(self) -> int:
        return len(self.items)


@dataclass
class RunMetrics:
    """Accumulates per-tick and per-frame figures; ``summary()`` reduces them.

    Memory is bounded whatever the flight's length: the distance error, the setpoint
    gaps and the state durations are running figures; the trajectory samples (for the
    plot) and the latencies (for percentiles) are decimated series.
    """

    follow_distance_m: float
    central_fraction: float = 0.30
    max_samples: int = 20_000
    settle_s: float = 10.0
    settle_band_m: float = 1.0
    frames_total: int = 0
    frames_target_visible: int = 0
    frames_in_centre: int = 0
    # FOLLOWING frames alone (not LOST): how many, and with the target's box centre within
    # the central fraction across (x), up and down (y) and both.
    following_frames: int = 0
    following_centred_x: int = 0
    following_centred_y: int = 0
    following_centred_both: int = 0
    track_losses: int = 0
    setpoints_sent: int = 0
    first_setpoint_s: float | None = None
    last_setpoint_s: float | None = None
    largest_setpoint_gap_s: float | None = None
    distance_error_sq_sum_m2: float = 0.0
    distance_error_count: int = 0
    engaged_s: float | None = None  # the first entry into FOLLOWING
    steady_error_sq_sum_m2: float = 0.0
    steady_error_count: int = 0
    steady_error_max_m: float | None = None
    last_outside_band_s: float | None = None  # after engage, |error| > settle_band_m
    first_sample_after_engage_s: float | None = None
    first_inside_after_outside_s: float | None = None
    max_speed_m_s: float | None = None
    max_distance_to_target_m: float | None = None
    max_distance_following_m: float | None = None  # the same, FOLLOWING only (not LOST)
    engage_window_s: float = 5.0
    distance_at_engage_m: float | None = None
    max_distance_after_engage_m: float | None = None  # within engage_window_s
    _state: FollowState | None = None
    _state_since_s: float = 0.0
    _durations_s: dict[str, float] = field(
        default_factory=lambda: {s.value: 0.0 for s in FollowState}
    )

    def __post_init__(self) -> None:
        self._distance_changed_s = -math.inf
        self._samples: DecimatedSeries[TrajectorySample] = DecimatedSeries(self.max_samples)
        self._latency_ms: DecimatedSeries[float] = DecimatedSeries(self.max_samples)
        self._gaps_ms: DecimatedSeries[float] = DecimatedSeries(self.max_samples)

    @property
    def samples(self) -> list[TrajectorySample]:
        """The kept trajectory samples, oldest first (decimated on long flights)."""
        return self._samples.items

    @property
    def frame_to_setpoint_ms(self) -> list[float]:
        """The kept frame-to-setpoint latencies (decimated on long flights)."""
        return self._latency_ms.items

    def set_follow_distance(self, t_s: float, distance_m: float) -> None:
        """The follow distance the controller holds from ``t_s`` on (an operator may change
        it in flight): errors are measured against it, and the steady-state figures count
        again from ``settle_s`` after the change."""
        if distance_m != self.follow_distance_m:
            self.follow_distance_m = distance_m
            self._distance_changed_s = t_s

    def on_state(self, t_s: float, state: FollowState) -> None:
        """Record a state transition (for durations and loss counts)."""
        if state == FollowState.FOLLOWING and self.engaged_s is None:
            self.engaged_s = t_s
        if self._state is not None:
            if state == FollowState.LOST and self._state != state:
                self.track_losses += 1
            self._durations_s[self._state.value] += max(0.0, t_s - self._state_since_s)
        self._state, self._state_since_s = state, t_s

    def on_setpoint(self, t_s: float, frame_capture_s: float | None) -> None:
        """A motion setpoint went to the vehicle; ``frame_capture_s`` of the frame it used."""
        if self.last_setpoint_s is not None:
            gap = t_s - self.last_setpoint_s
            if self.largest_setpoint_gap_s is None or gap > self.largest_setpoint_gap_s:
                self.largest_setpoint_gap_s = gap
            self._gaps_ms.append(gap * 1000.0)
        if self.first_setpoint_s is None:
            self.first_setpoint_s = t_s
        self.last_setpoint_s = t_s
        self.setpoints_sent += 1
        if frame_capture_s is not None:
            self._latency_ms.append((t_s - frame_capture_s) * 1000.0)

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
        following = state == FollowState.FOLLOWING
        self.following_frames += following
        if box_xywh_px is None:
            return None
        self.frames_target_visible += 1
        x, y, w, h = box_xywh_px
        ex = (x + w / 2.0 - width_px / 2.0) / width_px
        ey = (y + h / 2.0 - height_px / 2.0) / height_px
        half = self.central_fraction / 2.0
        in_x, in_y = abs(ex) <= half, abs(ey) <= half
        if in_x and in_y:
            self.frames_in_centre += 1
        if following:
            self.following_centred_x += in_x
            self.following_centred_y += in_y
            self.following_centred_both += in_x and in_y
        return math.hypot(ex, ey)

    def add_sample(self, sample: TrajectorySample) -> None:
        """Record one control-tick sample (``t_s`` on the clock of ``on_state``)."""
        if sample.speed_m_s is not None:
            self.max_speed_m_s = max(self.max_speed_m_s or 0.0, sample.speed_m_s)
        engaged = self.engaged_s is not None and sample.t_s >= self.engaged_s
        commanding = sample.state in (FollowState.FOLLOWING, FollowState.LOST)
        if engaged and commanding and sample.distance_m is not None:
            # The fly-away check: only while the app commands the vehicle (a target that
            # walks away from a vehicle held in HOLD is not the app flying away).
            self.max_distance_to_target_m = max(
                self.max_distance_to_target_m or 0.0, sample.distance_m
            )
            if sample.state == FollowState.FOLLOWING:
                # Apart from LOST, where the app commands a stop: a fast vehicle coasts on
                # while it brakes and the target moves on.
                self.max_distance_following_m = max(
                    self.max_distance_following_m or 0.0, sample.distance_m
                )
        if engaged and sample.distance_m is not None:
            assert self.engaged_s is not None
            if self.distance_at_engage_m is None:
                self.distance_at_engage_m = sample.distance_m
            if sample.t_s <= self.engaged_s + self.engage_window_s:
                self.max_distance_after_engage_m = max(
                    self.max_distance_after_engage_m or 0.0, sample.distance_m
                )
        if sample.state == FollowState.FOLLOWING and sample.distance_m:
            error = sample.distance_m - self.follow_distance_m
            self.distance_error_sq_sum_m2 += error * error
            self.distance_error_count += 1
            if engaged:
                self._settling(sample.t_s, error)
        self._samples.append(sample)

    def _settling(self, t_s: float, error_m: float) -> None:
        assert self.engaged_s is not None
        if self.first_sample_after_engage_s is None:
            self.first_sample_after_engage_s = t_s
        if abs(error_m) > self.settle_band_m:
            self.last_outside_band_s = t_s
            self.first_inside_after_outside_s = None
        elif self.first_inside_after_outside_s is None:
            self.first_inside_after_outside_s = t_s
        if t_s >= max(self.engaged_s, self._distance_changed_s) + self.settle_s:
            self.steady_error_sq_sum_m2 += error_m * error_m
            self.steady_error_count += 1
            self.steady_error_max_m = max(self.steady_error_max_m or 0.0, abs(error_m))

    @property
    def settle_time_s(self) -> float | None:
        """From engage to the first sample after which the error stayed within the band
        (``settle_band_m``, 1 m) to the end; None when it never settled."""
        if self.engaged_s is None or self.first_sample_after_engage_s is None:
            return None
        if self.last_outside_band_s is None:
            return self.first_sample_after_engage_s - self.engaged_s
        if self.first_inside_after_outside_s is None:
            return None
        return self.first_inside_after_outside_s - self.engaged_s

    def state_durations_s(self, end_s: float) -> dict[str, float]:
        """Seconds spent in each state."""
        out = dict(self._durations_s)
        if self._state is not None:
            out[self._state.value] += max(0.0, end_s - self._state_since_s)
        return out

    def _following_share(self, count: int) -> float | None:
        return count / self.following_frames if self.following_frames else None

    def summary(self, end_s: float) -> dict[str, object]:
        """The reduced figures (JSON-ready)."""
        n = self.distance_error_count
        first, last = self.first_setpoint_s, self.last_setpoint_s
        span = last - first if first is not None and last is not None else 0.0
        lat = np.array(self._latency_ms.items)
        gap = self.largest_setpoint_gap_s
        return {
            "state_durations_s": self.state_durations_s(end_s),
            "track_losses": self.track_losses,
            "distance_error_rms_m": math.sqrt(self.distance_error_sq_sum_m2 / n) if n else None,
            "steady_state_distance_error_rms_m": (
                math.sqrt(self.steady_error_sq_sum_m2 / self.steady_error_count)
                if self.steady_error_count
                else None
            ),
            "distance_error_max_m": self.steady_error_max_m,
            "settle_s": self.settle_s,
            "settle_time_s": self.settle_time_s,
            "max_speed_m_s": self.max_speed_m_s,
            "max_distance_to_target_m": self.max_distance_to_target_m,
            "max_distance_following_m": self.max_distance_following_m,
            "engage_fall_back_m": (
                self.max_distance_after_engage_m - self.distance_at_engage_m
                if self.max_distance_after_engage_m is not None
                and self.distance_at_engage_m is not None
                else None
            ),
            "frames_following": self.frames_total,
            "frames_target_visible": self.frames_target_visible,
            "target_in_central_30pct_share": self.frames_in_centre / self.frames_total
            if self.frames_total
            else None,
            "following_frames": self.following_frames,
            "following_centred_x_share": self._following_share(self.following_centred_x),
            "following_centred_y_share": self._following_share(self.following_centred_y),
            "following_centred_share": self._following_share(self.following_centred_both),
            "setpoints_sent": self.setpoints_sent,
            "setpoint_rate_hz": (self.setpoints_sent - 1) / span if span > 0 else 0.0,
            "setpoint_largest_gap_ms": gap * 1000.0 if gap is not None else None,
            "setpoint_gap_ms_p99": (
                float(np.percentile(self._gaps_ms.items, 99)) if self._gaps_ms.items else None
            ),
            "frame_to_setpoint_latency_ms_p50": float(np.percentile(lat, 50)) if lat.size else None,
            "frame_to_setpoint_latency_ms_p95": float(np.percentile(lat, 95)) if lat.size else None,
            "peak_rss_mb": round(peak_rss_mb(), 1),
        }
