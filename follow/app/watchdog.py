"""The watchdog thread behind the dead-man's switch (``follow.safety.deadman``).

MAVSDK keeps resending the last offboard setpoint by itself, so a hung control loop would
otherwise leave the vehicle flying its last velocity. The control loop beats the switch
every cycle; this thread, outside the event loop, polls it and, when it is overdue, calls
``on_trip`` from its own thread. ``on_trip`` must make the vehicle stop moving without the
event loop (the flight link's blocking ``emergency_stop``: a zero setpoint, then hold).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from follow.safety.deadman import DeadManSwitch

__all__ = ["Watchdog", "emergency_stop"]

_log = logging.getLogger(__name__)


class Watchdog:
    """Polls ``switch`` and calls ``on_trip(lateness_s)`` once per stall."""

    def __init__(
        self,
        switch: DeadManSwitch,
        on_trip: Callable[[float], None],
        poll_s: float = 0.02,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.switch = switch
        self._on_trip = on_trip
        self._poll_s = poll_s
        self._clock = clock
        self._stop = threading.Event()
        self.tripped = threading.Event()
        self.trip_times_s: list[float] = []
        self._thread = threading.Thread(target=self._run, name="watchdog", daemon=True)

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and wait for it."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while not self._stop.wait(self._poll_s):
            now_s = self._clock()
            if not self.switch.overdue(now_s):
                continue
            lateness_s = self.switch.lateness_s(now_s)
            self.switch.trip()
            self.trip_times_s.append(now_s)
            _log.error("control loop %.2f s late: stopping the vehicle", lateness_s)
            try:
                self._on_trip(lateness_s)
            except Exception:  # the watchdog must outlive whatever the link does
                _log.exception("dead-man's switch action failed")
            self.tripped.set()


def emergency_stop(link: Any, lateness_s: float) -> tuple[str, str | None]:
    """From the watchdog thread: stop the vehicle through ``link``'s thread-safe emergency
    stop (a zero setpoint, then hold) without the event loop. Returns what was done and,
    where it failed, why; the state machine learns of the trip either way."""
    outcome, error = "no flight link", None
    if link is not None:
        try:
            outcome = link.emergency_stop()
        except Exception as exc:  # the state machine must learn of the trip regardless
            outcome, error = "failed", f"{type(exc).__name__}: {exc}"
    _log.error("dead-man's switch: %s (loop %.2f s late)", outcome, lateness_s)
    return outcome, error
