"""How much of a commanded horizontal speed the vehicle actually flies.

A multicopter under offboard velocity control does not always fly the speed it is told:
a real PX4 SITL flew a 2 m/s body setpoint at 1.5-1.6 m/s (docs/control.md). A
controller that assumes it does falls behind a fast target and never closes the gap.
``SpeedRatioEstimator`` measures the ratio in flight, from the command sent and the
velocity that telemetry reports, and the controller divides its horizontal command by it.

The vehicle is modelled as flying ``ratio`` times its command through a first-order lag
of ``lag_s``; the command is passed through that lag before it is compared. Only samples
that can say something are used: the lagged command is at least ``min_speed_m_s`` and
has held within ``steady_tolerance`` of its value for ``steady_s`` (a wrong lag then
matters little). The ratio is the least-squares fit of achieved onto lagged commanded
velocity (NED, both axes), with older samples forgotten over ``forget_tau_s``; it is
``initial_ratio`` (1.0: no correction) until ``min_evidence_s`` of such samples have been
seen, and bounded to ``[min_ratio, max_ratio]`` always.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from follow.core.types import Telemetry, VelocityCommand

__all__ = ["SpeedRatioEstimator"]


@dataclass(frozen=True)
class _Command:
    t_s: float
    north_m_s: float
    east_m_s: float


class SpeedRatioEstimator:
    """Achieved over commanded horizontal speed, learned from steady flight."""

    def __init__(
        self,
        lag_s: float = 0.35,
        steady_s: float = 1.0,
        steady_tolerance: float = 0.15,
        min_speed_m_s: float = 1.0,
        forget_tau_s: float = 20.0,
        min_evidence_s: float = 2.0,
        min_ratio: float = 0.5,
        max_ratio: float = 1.5,
        initial_ratio: float = 1.0,
    ) -> None:
        if not 0.0 < min_ratio <= 1.0 <= max_ratio:
            raise ValueError(f"ratio bounds must hold 1.0, got [{min_ratio}, {max_ratio}]")
        if not min_ratio <= initial_ratio <= max_ratio:
            raise ValueError(f"initial_ratio {initial_ratio} outside [{min_ratio}, {max_ratio}]")
        self.initial_ratio = initial_ratio
        self.lag_s = lag_s
        self.steady_s = steady_s
        self.steady_tolerance = steady_tolerance
        self.min_speed_m_s = min_speed_m_s
        self.forget_tau_s = forget_tau_s
        self.min_evidence_s = min_evidence_s
        self.min_ratio, self.max_ratio = min_ratio, max_ratio
        self._commands: deque[_Command] = deque()
        self._num = 0.0  # forgetting sums of achieved . commanded and commanded . commanded
        self._den = 0.0
        self._evidence_s = 0.0  # seconds of usable samples (forgotten like the sums)
        self._last_t_s = math.nan
        self._since_s = math.nan  # the first sample since the start or an interruption
        self._lagged = (0.0, 0.0)  # the command through the vehicle's lag (NED)

    @property
    def ratio(self) -> float:
        """The measured ratio, or ``initial_ratio`` while the evidence is too thin."""
        if self._evidence_s < self.min_evidence_s or self._den <= 0.0:
            return self.initial_ratio
        return min(self.max_ratio, max(self.min_ratio, self._num / self._den))

    @property
    def evidence_s(self) -> float:
        """Seconds of steady flight behind the estimate (older seconds count less)."""
        return self._evidence_s

    def interrupt(self) -> None:
        """The vehicle is no longer flying our commands (a stop, HOLD, a takeover): the
        command history is dropped; what was learned is kept."""
        self._commands.clear()
        self._last_t_s = math.nan
        self._since_s = math.nan

    def observe(
        self,
        telemetry: Telemetry,
        previous: Telemetry,
        command: VelocityCommand,
        flying_ours: bool,
    ) -> None:
        """One control tick: ``command`` is the body-frame command in force (sent the tick
        before), ``telemetry`` and ``previous`` this tick's and the last tick's snapshots.

        ``flying_ours`` False (not FOLLOWING, not streaming) interrupts; a snapshot with no
        new position sample adds nothing. The app and the replay both call this, so that a
        replay reproduces the app's commands.
        """
        if not flying_ours:
            self.interrupt()
            return
        if telemetry.t_position_s <= previous.t_position_s:
            return
        yaw = math.radians(telemetry.yaw_deg)
        cy, sy = math.cos(yaw), math.sin(yaw)
        self.update(
            telemetry.t_position_s,
            command.forward_m_s * cy - command.right_m_s * sy,
            command.forward_m_s * sy + command.right_m_s * cy,
            telemetry.vel_north_m_s,
            telemetry.vel_east_m_s,
        )

    def update(
        self,
        t_s: float,
        command_north_m_s: float,
        command_east_m_s: float,
        velocity_north_m_s: float,
        velocity_east_m_s: float,
    ) -> None:
        """One sample: the command in force at ``t_s`` (NED) and the velocity then."""
        values = (t_s, command_north_m_s, command_east_m_s, velocity_north_m_s, velocity_east_m_s)
        if not all(math.isfinite(v) for v in values):
            return
        if math.isfinite(self._last_t_s) and t_s <= self._last_t_s:
            return
        dt_s = t_s - self._last_t_s if math.isfinite(self._last_t_s) else 0.0
        self._last_t_s = t_s
        if not math.isfinite(self._since_s):
            self._since_s = t_s
            self._lagged = (command_north_m_s, command_east_m_s)
        else:
            k = 1.0 - math.exp(-dt_s / self.lag_s)
            n, e = self._lagged
            self._lagged = (n + k * (command_north_m_s - n), e + k * (command_east_m_s - e))
        cmd = _Command(t_s, *self._lagged)
        self._commands.append(cmd)
        while self._commands[0].t_s < t_s - self.steady_s:
            self._commands.popleft()
        if dt_s <= 0.0:
            return
        decay = math.exp(-dt_s / self.forget_tau_s)
        self._num *= decay
        self._den *= decay
        self._evidence_s *= decay
        if t_s - self._since_s < self.steady_s or not self._steady(cmd):
            return
        self._num += (velocity_north_m_s * cmd.north_m_s + velocity_east_m_s * cmd.east_m_s) * dt_s
        self._den += (cmd.north_m_s**2 + cmd.east_m_s**2) * dt_s
        self._evidence_s += dt_s

    def _steady(self, now: _Command) -> bool:
        """The lagged command is fast enough and has held its value over the window."""
        speed = math.hypot(now.north_m_s, now.east_m_s)
        if speed < self.min_speed_m_s:
            return False
        tolerance = self.steady_tolerance * speed
        return all(
            math.hypot(c.north_m_s - now.north_m_s, c.east_m_s - now.east_m_s) <= tolerance
            for c in self._commands
        )
