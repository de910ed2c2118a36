"""The gimbal's health while the app points it, and whether the app may point it.

Pure and synchronous, like the supervisor. While the app points the gimbal
(``start``..``stop``), each tick's ``judge``:

- a *fault* (the app holds, as for a stalled camera): no attitude reported for longer
  than ``attitude_timeout_s``; the attitude farther than ``max_attitude_error_deg`` from
  where the commanded rates should have put it for longer than
  ``attitude_error_timeout_s``; the gimbal manager not reporting the app in control
  within ``control_confirm_s`` of taking it;
- a *yield*: the gimbal manager reports another component in control (or, after the app
  had it, nobody): the app stops pointing the gimbal and does not take it back until the
  operator engages again; it never fights another controller.

Where the rates should have put the gimbal is their integral from its attitude when the
app took control, bounded to the configured travel, and pulled toward the reported
attitude over ``_LEAK_S`` so that a gimbal that turns a little less or more than asked
does not add up to a fault over a long flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from follow.config.gimbal import GimbalConfig
from follow.core.types import GIMBAL_APP_CONTROLS, GimbalCommand, Telemetry
from follow.estimation.gimbal_attitude import GimbalAttitude

__all__ = ["GimbalVerdict", "GimbalWatch"]

_LEAK_S = 5.0


@dataclass(frozen=True)
class GimbalVerdict:
    """What the watch found: ``kind`` is ``"fault"`` (hold) or ``"yield"`` (stop pointing)."""

    kind: str
    reason: str


def _wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


class GimbalWatch:
    """See the module docstring."""

    def __init__(self, config: GimbalConfig) -> None:
        self.config = config
        self.pointing = False
        self._start_s = math.nan
        self._confirmed = False
        self._expected: tuple[float, float] | None = None  # pitch, yaw (deg)
        self._expected_s = math.nan
        self._far_since_s = math.nan

    def blocker(self, telemetry: Telemetry, now_s: float) -> str | None:
        """Why the app may not start pointing the gimbal now, or None."""
        controller = telemetry.gimbal_controller
        if controller and controller != GIMBAL_APP_CONTROLS:
            return f"gimbal controlled by {controller}: the app does not take it over"
        age_s = now_s - telemetry.t_gimbal_s
        if telemetry.t_gimbal_s <= 0.0 or not math.isfinite(telemetry.gimbal_pitch_deg):
            return "gimbal.enabled but the vehicle reports no gimbal attitude (docs/gimbal.md)"
        if not age_s <= self.config.attitude_timeout_s:
            return f"gimbal attitude stale ({age_s:.1f} s old)"
        return None

    def start(self, now_s: float, attitude: GimbalAttitude | None) -> None:
        """The app takes control of the gimbal at ``now_s``, which is at ``attitude``."""
        self.pointing = True
        self._start_s = now_s
        self._confirmed = False
        self._expected = None if attitude is None else (attitude.pitch_deg, attitude.yaw_deg)
        self._expected_s = now_s
        self._far_since_s = math.nan

    def stop(self) -> None:
        """The app released the gimbal (or yielded it)."""
        self.pointing = False
        self._expected = None

    def judge(
        self,
        telemetry: Telemetry,
        latest: GimbalAttitude | None,
        sent: GimbalCommand,
        now_s: float,
    ) -> GimbalVerdict | None:
        """One tick while pointing: ``latest`` is the newest attitude kept and ``sent``
        the rates in force since the last tick. None: all is well."""
        if not self.pointing:
            return None
        c = self.config
        controller = telemetry.gimbal_controller
        if controller == GIMBAL_APP_CONTROLS:
            self._confirmed = True
        elif controller:
            return GimbalVerdict("yield", f"gimbal taken over by {controller}")
        elif self._confirmed:
            return GimbalVerdict("yield", "gimbal control released by its manager")
        elif now_s - self._start_s > c.control_confirm_s:
            return GimbalVerdict(
                "fault",
                f"the gimbal manager did not report the app in control within "
                f"{c.control_confirm_s:g} s",
            )
        since_s = now_s - max(telemetry.t_gimbal_s, self._start_s)
        if not since_s <= c.attitude_timeout_s:
            return GimbalVerdict(
                "fault", f"gimbal stopped reporting its attitude ({since_s:.1f} s)"
            )
        return self._far(latest, sent, now_s)

    def _far(
        self, latest: GimbalAttitude | None, sent: GimbalCommand, now_s: float
    ) -> GimbalVerdict | None:
        """Whether the attitude stayed far from where the rates should have put it."""
        c = self.config
        if latest is None:
            return None
        if self._expected is None:
            self._expected = (latest.pitch_deg, latest.yaw_deg)
        dt_s = max(now_s - self._expected_s, 0.0)
        self._expected_s = now_s
        pitch, yaw = self._expected
        pitch = min(max(pitch + sent.pitch_rate_deg_s * dt_s, c.min_pitch_deg), c.max_pitch_deg)
        yaw = min(max(yaw + sent.yaw_rate_deg_s * dt_s, -c.max_yaw_deg), c.max_yaw_deg)
        pull = min(1.0, dt_s / _LEAK_S)
        pitch += pull * (latest.pitch_deg - pitch)
        yaw += pull * _wrap_deg(latest.yaw_deg - yaw)
        self._expected = (pitch, yaw)
        error = max(abs(latest.pitch_deg - pitch), abs(_wrap_deg(latest.yaw_deg - yaw)))
        if error <= c.max_attitude_error_deg:
            self._far_since_s = math.nan
            return None
        if not math.isfinite(self._far_since_s):
            self._far_since_s = now_s
        if now_s - self._far_since_s < c.attitude_error_timeout_s:
            return None
        return GimbalVerdict(
            "fault",
            f"gimbal at pitch {latest.pitch_deg:.1f}, yaw {latest.yaw_deg:.1f} deg is "
            f"{error:.0f} deg from where it was sent for "
            f"{now_s - self._far_since_s:.1f} s",
        )
