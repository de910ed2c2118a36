"""PID visual servoing: a target estimate in, a body-frame velocity command out.

- Yaw rate from the horizontal bearing of the target (keep it centred).
- Forward speed from ``range - follow_distance_m`` plus the target's velocity fed forward
  (projected into the body frame; the lateral part goes to the right axis).
- Vertical speed from ``height - follow_height_m`` (``vertical_mode: height``), or from
  the target's vertical offset from the optical axis (``vertical_mode: centre``).
- Optional lateral station keeping: hold the drone at ``lateral_offset_deg`` around the
  moving target from straight behind it (positive: on the target's right).

Each axis: PID with deadband, anti-windup and a filtered derivative on the measurement
(``follow.control.pid``), then an output limit and a slew (acceleration) limit. The horizontal
command is divided by the vehicle's measured speed ratio (``set_vehicle_speed_ratio``,
``follow.estimation.speed_ratio``; bounded by ``max_speed_compensation``) before those limits. The
loop may run faster than the tracker: an estimate seen again (same ``t_s``) updates P
and I but not the derivative. No estimate, or a bad one, gives the zero command at once
and resets the loops; the next engage ramps up from zero. Pure and synchronous:
``step(estimate, dt_s)``. The safety filter (``follow.safety.supervisor``) still bounds whatever
comes out.
"""

from __future__ import annotations

import math
from typing import Any

from follow.config.controller import ControllerConfig
from follow.config.errors import ConfigError
from follow.config.loader import with_value
from follow.config.safety import SafetyConfig
from follow.control.pid import Pid, PidTerms, SlewLimiter, clamp
from follow.core.types import TargetEstimate, VelocityCommand
from follow.estimation.estimator import wrap_deg

__all__ = ["FollowController"]


class FollowController:
    """The visual-servoing controller; gains are settable at run time within bounds."""

    def __init__(
        self, config: ControllerConfig | None = None, safety: SafetyConfig | None = None
    ) -> None:
        """``safety``, when given, also bounds ``follow_height_m`` and ``follow_distance_m``
        set at run time (to the height band and below ``max_target_distance_m``)."""
        self.config = config or ControllerConfig()
        self.safety = safety
        c = self.config
        self._yaw = Pid(0, 0, 0, 1, 0)
        self._forward = Pid(0, 0, 0, 1, 0)
        self._vertical = Pid(0, 0, 0, 1, 0)
        self._slew = {
            "forward": SlewLimiter(c.forward.max_accel_m_s2),
            "right": SlewLimiter(c.right_max_accel_m_s2),
            "down": SlewLimiter(c.vertical.max_accel_m_s2),
            "yaw": SlewLimiter(c.yaw.max_accel_deg_s2),
        }
        self._apply(c)
        self.last_command = VelocityCommand.zero()
        self._last_estimate_t_s = math.nan
        self.vehicle_speed_ratio = 1.0
        self._forward_unscaled_m_s = 0.0  # the last forward command before the compensation
        self._range_setpoint_m = math.nan  # the planned approach's setpoint (nan: none yet)
        self._closing_m_s = 0.0  # its speed toward follow_distance_m

    # -- runtime parameters -------------------------------------------------------------

    def params(self) -> dict[str, Any]:
        """Every settable parameter by dotted name (``yaw.kp_per_s``, ``follow_distance_m``)."""
        out: dict[str, Any] = {}
        for key, value in self.config.model_dump().items():
            if isinstance(value, dict):
                out.update({f"{key}.{k}": v for k, v in value.items()})
            else:
                out[key] = value
        return out

    def set_param(self, name: str, value: Any) -> ControllerConfig:
        """Set one parameter by dotted name; validated against the config's bounds.

        Raises ``follow.config.ConfigError`` (a ``ValueError``) naming the field and the
        reason, and then changes nothing. Integrators and filters keep their state.
        """
        config = with_value(self.config, name, value, origin="set")
        if self.safety is not None:
            reason = _outside_envelope(config, self.safety)
            if reason is not None:
                raise ConfigError.single("set", name, reason)
        self._apply(config)
        self.config = config
        return config

    def _apply(self, c: ControllerConfig) -> None:
        for pid, axis, limit, deadband in (
            (self._yaw, c.yaw, c.yaw.max_rate_deg_s, c.yaw.deadband_deg),
            (self._forward, c.forward, c.forward.max_speed_m_s, c.forward.deadband_m),
            (self._vertical, c.vertical, c.vertical.max_speed_m_s, c.vertical.deadband_m),
        ):
            pid.kp, pid.ki, pid.kd = axis.kp_per_s, axis.ki_per_s2, axis.kd
            pid.output_limit = limit
            pid.integral_limit = axis.integral_limit_frac * limit
            pid.deadband = deadband
            pid.d_filter_tau_s = axis.d_filter_tau_s
            band = axis.integral_band
            pid.integral_band = math.inf if band is None else band
        self._slew["forward"].max_rate = c.forward.max_accel_m_s2
        self._slew["right"].max_rate = c.right_max_accel_m_s2
        self._slew["down"].max_rate = c.vertical.max_accel_m_s2
        self._slew["yaw"].max_rate = c.yaw.max_accel_deg_s2

    # -- control ------------------------------------------------------------------------

    def reset(self) -> None:
        """Zero every loop and the slew state (a stop, a new target, a disengage)."""
        for pid in (self._yaw, self._forward, self._vertical):
            pid.reset()
        for limiter in self._slew.values():
            limiter.reset(0.0)
        self.last_command = VelocityCommand.zero()
        self._last_estimate_t_s = math.nan
        self._range_setpoint_m = math.nan
        self._closing_m_s = 0.0
        self._forward_unscaled_m_s = 0.0

    def set_vehicle_speed_ratio(self, ratio: float) -> None:
        """The vehicle's measured achieved-over-commanded horizontal speed
        (``follow.estimation.speed_ratio``); a bad value counts as 1.0. Kept across resets.

        When the compensation changes, the forward integral moves toward zero by what
        keeps the forward command unchanged, never past zero. Growing, the compensation
        takes over the speed the integral had built for the vehicle's under-tracking;
        counted twice, it pushed the vehicle past the follow distance. An integral held
        outside its band must not cancel the compensation, hence the stop at zero.
        """
        before = self.speed_compensation
        self.vehicle_speed_ratio = ratio if math.isfinite(ratio) and ratio > 0.0 else 1.0
        after = self.speed_compensation
        integral = self._forward.integral
        delta = self._forward_unscaled_m_s * (before / after - 1.0)
        if after != before and delta * integral < 0.0:
            self._forward.shift_integral(math.copysign(min(abs(delta), abs(integral)), delta))

    @property
    def speed_compensation(self) -> float:
        """The factor applied to the horizontal command: 1 / ratio, bounded."""
        c = self.config
        if not c.speed_compensation:
            return 1.0
        bound = c.max_speed_compensation
        return clamp(1.0 / self.vehicle_speed_ratio, 1.0 / bound, bound)

    @property
    def range_setpoint(self) -> tuple[float, float]:
        """The planned approach's range setpoint (m, NaN before the first step or without
        a plan) and its closing speed (m/s, positive while closing in)."""
        return self._range_setpoint_m, self._closing_m_s

    @property
    def terms(self) -> dict[str, PidTerms]:
        """The PID terms of the last step per axis (for logs and tuning)."""
        return {"yaw": self._yaw.last, "forward": self._forward.last, "down": self._vertical.last}

    def step(self, estimate: TargetEstimate | None, dt_s: float) -> VelocityCommand:
        """One control step over ``dt_s`` seconds; None or a bad estimate gives zero."""
        if not math.isfinite(dt_s) or dt_s < 0.0 or not _usable(estimate):
            self.reset()
            return self.last_command
        assert estimate is not None
        if dt_s == 0.0:
            return self.last_command
        c = self.config
        new = estimate.t_s != self._last_estimate_t_s
        self._last_estimate_t_s = estimate.t_s
        bearing = estimate.bearing_body_deg
        if not math.isfinite(bearing):
            bearing = estimate.bearing_deg
        yaw_rate = self._yaw.step(bearing, 0.0, dt_s, new)
        setpoint_m, closing_m_s = self._range_setpoint(estimate.range_m, dt_s)
        # No integral while the planned setpoint still moves: lagging a moving plan is not
        # an offset to remove, and an integral grown on it pushes past the distance.
        moving = closing_m_s != 0.0
        forward = self._forward.step(estimate.range_m, setpoint_m, dt_s, new, not moving)
        forward += closing_m_s
        down = self._vertical_step(estimate, dt_s, new)
        right = 0.0
        ff_forward, ff_right = _feedforward(estimate, c.feedforward_gain)
        # What the loop wants the vehicle to fly, scaled for how much of a command it flies.
        scale = self.speed_compensation
        self._forward_unscaled_m_s = forward + ff_forward
        forward = (forward + ff_forward) * scale
        right = (right + ff_right + self._lateral(estimate, bearing)) * scale
        command = VelocityCommand(
            forward_m_s=self._slew["forward"].step(
                clamp(forward, -c.forward.max_speed_m_s, c.forward.max_speed_m_s), dt_s
            ),
            right_m_s=self._slew["right"].step(
                clamp(right, -c.right_max_speed_m_s, c.right_max_speed_m_s), dt_s
            ),
            down_m_s=self._slew["down"].step(
                clamp(down, -c.vertical.max_speed_m_s, c.vertical.max_speed_m_s), dt_s
            ),
            yaw_rate_deg_s=self._slew["yaw"].step(
                clamp(yaw_rate, -c.yaw.max_rate_deg_s, c.yaw.max_rate_deg_s), dt_s
            ),
        )
        self.last_command = command
        return command

    def _range_setpoint(self, range_m: float, dt_s: float) -> tuple[float, float]:
        """The range setpoint and its closing speed (forward m/s) this step.

        Without ``approach_speed_m_s``: ``follow_distance_m``, 0. With it, the planned
        approach: from the range at the first step after a reset, the setpoint moves
        toward the follow distance at a speed that grows and shrinks by at most
        ``approach_accel_m_s2`` (a trapezoid: it slows so as to arrive without overshoot)
        and never exceeds ``approach_speed_m_s``; its speed is fed forward, so the loop
        only corrects the vehicle's deviation from the plan.
        """
        c = self.config
        goal = c.follow_distance_m
        if c.approach_speed_m_s is None:
            return goal, 0.0
        if not math.isfinite(self._range_setpoint_m):
            self._range_setpoint_m, self._closing_m_s = range_m, 0.0
        gap = self._range_setpoint_m - goal
        a = c.approach_accel_m_s2
        speed = abs(self._closing_m_s)
        # The speed from which braking at ``a`` stops at the goal, one step ahead.
        wanted = min(c.approach_speed_m_s, math.sqrt(2.0 * a * max(abs(gap) - speed * dt_s, 0.0)))
        speed = clamp(wanted, speed - a * dt_s, speed + a * dt_s)
        step = min(speed * dt_s, abs(gap))
        self._range_setpoint_m -= math.copysign(step, gap)
        self._closing_m_s = math.copysign(speed, gap) if step < abs(gap) else 0.0
        # Closing (range setpoint falling) is forward flight.
        return self._range_setpoint_m, self._closing_m_s

    def _vertical_step(self, estimate: TargetEstimate, dt_s: float, new: bool) -> float:
        """Down speed toward the follow height, or toward centring the target vertically."""
        if self.config.vertical_mode == "centre":
            elevation = estimate.elevation_deg
            if not (math.isfinite(elevation) and abs(elevation) < 80.0):
                return 0.0
            # The target's vertical offset from the optical axis at its range, in metres:
            # positive (below the axis) means too high or too close, so sink.
            offset_m = estimate.range_m * math.tan(math.radians(elevation))
            return self._vertical.step(offset_m, 0.0, dt_s, new)
        if not math.isfinite(estimate.vehicle_height_m):
            return 0.0
        height = estimate.vehicle_height_m
        return self._vertical.step(height, self.config.follow_height_m, dt_s, new)

    def _lateral(self, estimate: TargetEstimate, bearing_body_deg: float) -> float:
        """Right speed that moves the drone around the target toward the offset angle."""
        c = self.config
        if c.lateral_offset_deg is None or not math.isfinite(estimate.vehicle_yaw_deg):
            return 0.0
        vn, ve = estimate.target_vel_north_m_s, estimate.target_vel_east_m_s
        if math.hypot(vn, ve) < max(c.lateral_min_target_speed_m_s, 1e-3):
            return 0.0
        course_deg = math.degrees(math.atan2(ve, vn))
        from_target_deg = estimate.vehicle_yaw_deg + bearing_body_deg + 180.0
        desired_deg = course_deg + 180.0 - c.lateral_offset_deg
        error_rad = math.radians(wrap_deg(desired_deg - from_target_deg))
        # Moving right turns the line of sight clockwise seen from the target: the angle
        # from the target decreases, so a positive error needs a move to the left.
        return -c.lateral_gain_per_s * estimate.range_m * error_rad


def _outside_envelope(config: ControllerConfig, safety: SafetyConfig) -> str | None:
    if not safety.min_height_m <= config.follow_height_m <= safety.max_height_m:
        return f"follow_height_m must lie within {safety.min_height_m:g}..{safety.max_height_m:g} m"
    if config.follow_distance_m >= safety.max_target_distance_m:
        return f"follow_distance_m must be below {safety.max_target_distance_m:g} m"
    return None


def _feedforward(estimate: TargetEstimate, gain: float) -> tuple[float, float]:
    """The target's NED velocity in the body frame (forward, right), scaled by ``gain``."""
    yaw = estimate.vehicle_yaw_deg
    vn, ve = estimate.target_vel_north_m_s, estimate.target_vel_east_m_s
    if gain == 0.0 or not (math.isfinite(yaw) and math.isfinite(vn) and math.isfinite(ve)):
        return 0.0, 0.0
    cy, sy = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    return gain * (vn * cy + ve * sy), gain * (-vn * sy + ve * cy)


def _usable(estimate: TargetEstimate | None) -> bool:
    if estimate is None or not estimate.valid:
        return False
    return math.isfinite(estimate.range_m) and (
        math.isfinite(estimate.bearing_body_deg) or math.isfinite(estimate.bearing_deg)
    )
