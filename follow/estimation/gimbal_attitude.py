"""The gimbal's attitude over time: what the camera pointed at when a frame was taken.

The flight link stamps each reported attitude with its monotonic receive time
(``Telemetry.t_gimbal_s``); ``GimbalAttitudeHistory`` keeps the last two seconds of them
and interpolates to a frame's capture time, so that a box is cast from the camera as it
was for that frame, not as it is when the tracker's result arrives. ``gimbal_mount`` turns
an attitude into the camera mount the geometry uses.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections import deque
from dataclasses import dataclass

from follow.core.geometry import CameraMount
from follow.core.types import Telemetry

__all__ = ["GimbalAttitude", "GimbalAttitudeHistory", "gimbal_mount"]

_KEEP_S = 2.0


@dataclass(frozen=True)
class GimbalAttitude:
    """A gimbal attitude at a time: pitch from the horizon (up +), yaw from the heading
    (right +), in degrees; ``t_s`` monotonic."""

    t_s: float
    pitch_deg: float
    yaw_deg: float


def _wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


class GimbalAttitudeHistory:
    """The recent reported attitudes, oldest first (see the module docstring)."""

    def __init__(self, keep_s: float = _KEEP_S) -> None:
        self.keep_s = keep_s
        self._samples: deque[GimbalAttitude] = deque()

    def observe(self, telemetry: Telemetry) -> None:
        """Keep the snapshot's attitude when it is newer than the last one kept."""
        t_s = telemetry.t_gimbal_s
        pitch, yaw = telemetry.gimbal_pitch_deg, telemetry.gimbal_yaw_deg
        if not (t_s > 0.0 and math.isfinite(t_s) and math.isfinite(pitch) and math.isfinite(yaw)):
            return
        if self._samples and t_s <= self._samples[-1].t_s:
            return
        self._samples.append(GimbalAttitude(t_s, pitch, yaw))
        while self._samples and self._samples[0].t_s < t_s - self.keep_s:
            self._samples.popleft()

    @property
    def latest(self) -> GimbalAttitude | None:
        """The newest attitude kept, or None."""
        return self._samples[-1] if self._samples else None

    def clear(self) -> None:
        """Forget every attitude (the gimbal went away)."""
        self._samples.clear()

    def at(self, t_s: float) -> GimbalAttitude | None:
        """The attitude at ``t_s``: interpolated between the reports around it, the oldest
        or the newest kept outside them (never extrapolated); None with none kept."""
        samples = self._samples
        if not samples or not math.isfinite(t_s):
            return None
        times = [s.t_s for s in samples]
        i = bisect.bisect_right(times, t_s)
        if i == 0:
            return dataclasses.replace(samples[0], t_s=t_s)
        if i == len(samples):
            return dataclasses.replace(samples[-1], t_s=t_s)
        a, b = samples[i - 1], samples[i]
        f = (t_s - a.t_s) / (b.t_s - a.t_s)
        pitch = a.pitch_deg + f * (b.pitch_deg - a.pitch_deg)
        yaw = _wrap_deg(a.yaw_deg + f * _wrap_deg(b.yaw_deg - a.yaw_deg))
        return GimbalAttitude(t_s, pitch, yaw)


def gimbal_mount(mount: CameraMount, attitude: GimbalAttitude) -> CameraMount:
    """``mount`` pointed as the gimbal's ``attitude``: stabilised (the gimbal keeps its
    pitch from the horizon whatever the vehicle's roll and pitch), the lever arm kept."""
    return dataclasses.replace(
        mount,
        pitch_down_deg=-attitude.pitch_deg,
        yaw_deg=attitude.yaw_deg,
        roll_deg=0.0,
        stabilised=True,
    )
