"""The dead-man's switch: a thread outside the event loop that stops the vehicle when the
control loop misses its deadline.

MAVSDK keeps resending the last offboard setpoint by itself, so a hung control loop would
otherwise leave the vehicle flying its last velocity. The control loop calls ``kick()``
every cycle; if no kick arrives for ``deadline_s``, the watchdog calls ``on_trip`` from its
own thread (once per stall), which must make the vehicle stop moving without needing the
event loop (a zero setpoint, then hold, through the flight link's synchronous path).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

__all__ = ["DeadMansSwitch"]

_log = logging.getLogger(__name__)


class DeadMansSwitch:
    """Calls ``on_trip(stall_s)`` when ``kick`` has not been called for ``deadline_s``."""

    def __init__(
        self,
        deadline_s: float,
        on_trip: Callable[[float], None],
        poll_s: float = 0.02,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if deadline_s <= 0.0:
            raise ValueError(f"deadline_s must be positive, got {deadline_s}")
        self.deadline_s = deadline_s
        self._on_trip = on_trip
        self._poll_s = poll_s
        self._clock = clock
        self._last_kick_s = clock()
        self._armed = False
        self._tripped = False
        self.trip_count = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dead-mans-switch", daemon=True)

    def start(self) -> None:
        """Start the watchdog thread (disarmed until ``arm``)."""
        self._thread.start()

    def arm(self) -> None:
        """Start supervising (call when motion commands start flowing)."""
        self._last_kick_s = self._clock()
        self._tripped = False
        self._armed = True

    def disarm(self) -> None:
        """Stop supervising (no motion commands flow)."""
        self._armed = False

    @property
    def armed(self) -> bool:
        """Whether the switch is supervising."""
        return self._armed

    @property
    def tripped(self) -> bool:
        """True once the switch fired, until the next ``arm``."""
        return self._tripped

    def kick(self) -> None:
        """The control loop is alive."""
        self._last_kick_s = self._clock()

    def stop(self) -> None:
        """Stop the thread and wait for it."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._stop.wait(self._poll_s):
            if not self._armed or self._tripped:
                continue
            stall_s = self._clock() - self._last_kick_s
            if stall_s > self.deadline_s:
                self._tripped = True
                self.trip_count += 1
                _log.error("control loop stalled %.2f s: stopping the vehicle", stall_s)
                try:
                    self._on_trip(stall_s)
                except Exception:  # the watchdog must survive whatever the link does
                    _log.exception("dead-man's switch action failed")
