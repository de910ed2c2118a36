"""A reusable PID with derivative on the measurement, and a slew (rate) limiter.

Conventions: the error is ``measurement - setpoint`` and a positive output drives the
measurement down (forward speed closes the range, yaw rate cancels the bearing). Both
classes are pure state machines: the caller passes ``dt_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Pid", "PidTerms", "SlewLimiter", "clamp"]


def clamp(value: float, low: float, high: float) -> float:
    """``value`` bounded to ``[low, high]``."""
    return max(low, min(high, value))


@dataclass(frozen=True)
class PidTerms:
    """The terms of the last step, for logs and tuning."""

    p: float
    i: float
    d: float
    output: float


class Pid:
    """PID with a continuous deadband, conditional integration and a filtered D term.

    - Deadband: for P and D, errors inside ``deadband`` count as zero and larger ones
      shrink by it, so the output has no step at the band's edge; the integral sees the
      raw error, so no steady offset is left inside the band.
    - Anti-windup: the integral is bounded to ``integral_limit`` and stops growing while
      the output is saturated in the direction the error pushes, and (integral
      separation) while the error is larger than ``integral_band``: a large transient,
      such as closing in after engage, must not wind up an integral that then pushes
      past the setpoint for tens of seconds.
    - Derivative on the measurement (no kick when the setpoint changes), low-passed with
      time constant ``d_filter_tau_s``.
    """

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        output_limit: float,
        integral_limit: float,
        deadband: float = 0.0,
        d_filter_tau_s: float = 0.0,
        integral_band: float = math.inf,
    ) -> None:
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral_band = integral_band
        self.output_limit = output_limit
        self.integral_limit = integral_limit
        self.deadband = deadband
        self.d_filter_tau_s = d_filter_tau_s
        self._integral = 0.0  # the I term's contribution, in output units
        self._last_measurement: float | None = None
        self._since_sample_s = 0.0
        self._d_filtered = 0.0
        self.last = PidTerms(0.0, 0.0, 0.0, 0.0)

    def reset(self) -> None:
        """Forget the integral and the derivative history."""
        self._integral = 0.0
        self._last_measurement = None
        self._since_sample_s = 0.0
        self._d_filtered = 0.0
        self.last = PidTerms(0.0, 0.0, 0.0, 0.0)

    @property
    def integral(self) -> float:
        """The integral term's present contribution to the output."""
        return self._integral

    def shift_integral(self, delta: float) -> None:
        """Move the integral by ``delta`` (output units), within its limit: a bumpless
        transfer when what follows the PID changes its gain."""
        if math.isfinite(delta):
            self._integral = clamp(
                self._integral + delta, -self.integral_limit, self.integral_limit
            )

    def step(
        self,
        measurement: float,
        setpoint: float,
        dt_s: float,
        new_sample: bool = True,
        integrate: bool = True,
    ) -> float:
        """One update; returns the output bounded to ``±output_limit``.

        ``new_sample=False`` says the measurement is the same sample as last time (the
        loop runs faster than the sensor): P and I act as usual, the derivative holds its
        value instead of seeing a zero rate followed by a jump. ``integrate=False`` holds
        the integral (the setpoint is still moving). A non-finite measurement or
        setpoint, or ``dt_s <= 0``, resets and returns 0.
        """
        if not (math.isfinite(measurement) and math.isfinite(setpoint) and dt_s > 0.0):
            self.reset()
            return 0.0
        self._since_sample_s += dt_s
        error = measurement - setpoint
        raw_error = error
        in_band = abs(error) <= self.integral_band
        if abs(error) <= self.deadband:
            error = 0.0
        else:
            error -= math.copysign(self.deadband, error)
        p = self.kp * error
        if self._last_measurement is None:
            self._last_measurement, self._since_sample_s = measurement, 0.0
        elif new_sample:
            span = self._since_sample_s
            rate = (measurement - self._last_measurement) / span
            alpha = span / (self.d_filter_tau_s + span)
            self._d_filtered += alpha * (rate - self._d_filtered)
            self._last_measurement, self._since_sample_s = measurement, 0.0
        d = self.kd * self._d_filtered
        unsaturated = p + self._integral + d
        pushing_out = (unsaturated >= self.output_limit and error > 0.0) or (
            unsaturated <= -self.output_limit and error < 0.0
        )
        if integrate and in_band and not pushing_out:
            # The raw error, not the deadbanded one: the integral removes the steady offset
            # that the deadband alone would leave (up to the band's width).
            self._integral = clamp(
                self._integral + self.ki * raw_error * dt_s,
                -self.integral_limit,
                self.integral_limit,
            )
        output = clamp(p + self._integral + d, -self.output_limit, self.output_limit)
        self.last = PidTerms(p, self._integral, d, output)
        return output


class SlewLimiter:
    """Bounds how fast a value may change: ``|Δ| <= max_rate * dt_s`` per step."""

    def __init__(self, max_rate: float, initial: float = 0.0) -> None:
        self.max_rate = max_rate
        self.value = initial

    def reset(self, value: float = 0.0) -> None:
        """Jump to ``value`` (e.g. zero after a stop)."""
        self.value = value

    def step(self, target: float, dt_s: float) -> float:
        """Move toward ``target`` by at most ``max_rate * dt_s``; returns the new value."""
        if not math.isfinite(target):
            target = 0.0
        if dt_s > 0.0:
            limit = self.max_rate * dt_s
            self.value += clamp(target - self.value, -limit, limit)
        return self.value
