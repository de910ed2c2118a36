"""The gimbal loop: a target estimate and the gimbal's attitude in, gimbal rates out.

Apart from the vehicle's loops (``follow.control.controller``), with its own gains and
limits (``gimbal.pitch``, ``gimbal.yaw``). Each axis drives the gimbal's measured angle
toward where the target is, in angles that do not depend on the camera:

- pitch: toward the box centre's line of sight from the horizon (``los_pitch_deg``, from
  the frame the box came from), so a gimbal that moved since that frame is not moved
  again for the same error;
- yaw, ``mode: pitch_yaw``: toward the target's direction from the vehicle's heading now
  (its direction in NED when seen, less the heading now), within ``max_yaw_deg``; the
  vehicle's commanded yaw rate is fed back against it (``yaw_feedforward``), so that the
  vehicle's turn after the target does not carry the camera off it. The vehicle's own yaw
  loop steers on the target's bearing from the heading, so as the vehicle comes round,
  the gimbal's yaw returns to zero;
- yaw, ``mode: pitch``: toward zero (the camera looks along the heading).

A PI on each angle error, bounded to ``max_rate_deg_s`` and slew-limited, and no rate that
pushes past ``min_pitch_deg``..``max_pitch_deg`` or ``max_yaw_deg``. No estimate or no
attitude gives the zero command (the gimbal holds) and resets the loops. Pure and
synchronous: ``step(...)``.
"""

from __future__ import annotations

import math

from follow.config.gimbal import GimbalAxisConfig, GimbalConfig
from follow.control.pid import Pid, SlewLimiter, clamp
from follow.core.types import GimbalCommand, TargetEstimate
from follow.estimation.gimbal_attitude import GimbalAttitude

__all__ = ["GimbalController"]


def _wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


class _Axis:
    """One axis: PI on the angle error, rate limit, slew limit, travel limits."""

    def __init__(self, config: GimbalAxisConfig) -> None:
        self.config = config
        self.pid = Pid(
            config.kp_per_s,
            config.ki_per_s2,
            0.0,
            output_limit=config.max_rate_deg_s,
            integral_limit=0.3 * config.max_rate_deg_s,
            deadband=config.deadband_deg,
        )
        self.slew = SlewLimiter(config.max_accel_deg_s2)

    def reset(self) -> None:
        self.pid.reset()
        self.slew.reset(0.0)

    def step(
        self, angle_deg: float, goal_deg: float, low_deg: float, high_deg: float,
        feedforward_deg_s: float, dt_s: float,
    ) -> float:  # fmt: skip
        """The rate toward ``goal_deg`` (bounded to the travel) from ``angle_deg``."""
        goal = clamp(goal_deg, low_deg, high_deg)
        # Error = measurement - setpoint: a positive output lowers the angle.
        rate = -self.pid.step(angle_deg, goal, dt_s) + feedforward_deg_s
        limit = self.config.max_rate_deg_s
        rate = clamp(rate, -limit, limit)
        if (angle_deg <= low_deg and rate < 0.0) or (angle_deg >= high_deg and rate > 0.0):
            rate = 0.0  # at the end of its travel: never drive into the stop
        return self.slew.step(rate, dt_s)


class GimbalController:
    """The gimbal loop (see the module docstring)."""

    def __init__(self, config: GimbalConfig) -> None:
        self.config = config
        self._pitch = _Axis(config.pitch)
        self._yaw = _Axis(config.yaw)
        self.last_command = GimbalCommand.zero()

    def reset(self) -> None:
        """Zero both loops (a stop, a new target, control released)."""
        self._pitch.reset()
        self._yaw.reset()
        self.last_command = GimbalCommand.zero()

    def step(
        self,
        estimate: TargetEstimate | None,
        attitude: GimbalAttitude | None,
        vehicle_yaw_deg: float,
        vehicle_yaw_rate_deg_s: float,
        dt_s: float,
    ) -> GimbalCommand:
        """One step over ``dt_s``: ``attitude`` is the gimbal's newest, ``vehicle_yaw_deg``
        the heading now and ``vehicle_yaw_rate_deg_s`` the yaw rate the vehicle is being
        sent. Without a usable estimate or attitude: zero, and the loops reset."""
        c = self.config
        if not (math.isfinite(dt_s) and dt_s > 0.0) or attitude is None or not _usable(estimate):
            self.reset()
            return self.last_command
        assert estimate is not None
        pitch_rate = self._pitch.step(
            attitude.pitch_deg, estimate.los_pitch_deg, c.min_pitch_deg, c.max_pitch_deg, 0.0,
            dt_s,
        )  # fmt: skip
        goal_yaw, feedforward = 0.0, 0.0
        if c.mode == "pitch_yaw":
            direction = estimate.vehicle_yaw_deg + estimate.bearing_body_deg
            heading = (
                vehicle_yaw_deg if math.isfinite(vehicle_yaw_deg) else estimate.vehicle_yaw_deg
            )
            goal_yaw = _wrap_deg(direction - heading)
            if c.yaw_feedforward and math.isfinite(vehicle_yaw_rate_deg_s):
                feedforward = -vehicle_yaw_rate_deg_s
        yaw_rate = self._yaw.step(
            attitude.yaw_deg, goal_yaw, -c.max_yaw_deg, c.max_yaw_deg, feedforward, dt_s
        )
        self.last_command = GimbalCommand(pitch_rate_deg_s=pitch_rate, yaw_rate_deg_s=yaw_rate)
        return self.last_command


def _usable(estimate: TargetEstimate | None) -> bool:
    if estimate is None or not estimate.valid:
        return False
    return all(
        math.isfinite(v)
        for v in (estimate.los_pitch_deg, estimate.vehicle_yaw_deg, estimate.bearing_body_deg)
    )
