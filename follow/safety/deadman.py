"""The dead-man switch between the control loop and a watchdog outside the event loop.

The control loop calls ``beat(now_s)`` every cycle; a watchdog thread calls
``overdue(now_s)`` and, when it is True while ``armed``, makes the vehicle stop (zero
setpoint, then Hold) without waiting for the loop. MAVSDK keeps resending the last
setpoint on its own, so a hung loop must not leave a moving command in place.
Reads and writes are single attribute assignments (atomic in CPython): no lock is needed.
"""

from __future__ import annotations

import math

__all__ = ["DeadManSwitch"]


class DeadManSwitch:
    """Heartbeat with a deadline; ``armed`` only while setpoints stream."""

    def __init__(self, deadline_s: float, period_s: float) -> None:
        if not (deadline_s > 0.0 and period_s > 0.0):
            raise ValueError("deadline_s and period_s must be positive")
        self.deadline_s = deadline_s
        self.period_s = period_s
        self._last_beat_s = -math.inf
        self.armed = False
        self.trips = 0

    def arm(self, now_s: float) -> None:
        """Start guarding (offboard started); counts as a beat."""
        self._last_beat_s = now_s
        self.armed = True

    def disarm(self) -> None:
        """Stop guarding (offboard stopped)."""
        self.armed = False

    def beat(self, now_s: float) -> None:
        """The control loop completed a cycle at ``now_s``."""
        self._last_beat_s = now_s

    def lateness_s(self, now_s: float) -> float:
        """How far past its period the loop is (0 while on time)."""
        return max(0.0, now_s - self._last_beat_s - self.period_s)

    def overdue(self, now_s: float) -> bool:
        """True when armed and the loop is later than ``deadline_s`` past its period."""
        return self.armed and self.lateness_s(now_s) > self.deadline_s

    def trip(self) -> None:
        """The watchdog acted: disarm until the app re-arms it."""
        self.trips += 1
        self.armed = False
