"""The run's faults: counted, published, recorded and logged without flooding the log.

A tracker failing on every frame, a flight-link call refused, a watchdog trip: each is a
fault. Every one is counted (``count``), the newest are kept for the published state
(``newest``), each is written to the recording, and the log gets at most one line a
second from each source.
"""

from __future__ import annotations

import collections
import logging
import math
import time
from collections.abc import Callable
from typing import Any

__all__ = ["FaultLog"]

_log = logging.getLogger("follow.app.runtime")
_KEPT = 100  # the newest faults kept (count counts them all)


class FaultLog:
    """The faults of one run; call :meth:`add` on the event loop only."""

    def __init__(self, recorder: Callable[[], Any]) -> None:
        self._recorder = recorder
        self.newest: collections.deque[str] = collections.deque(maxlen=_KEPT)
        self.count = 0
        self._logged_s: dict[str, float] = {}

    def add(self, where: str, detail: str) -> None:
        """Log (at most once a second per ``where``), keep, count and record one fault."""
        now = time.monotonic()
        if now - self._logged_s.get(where, -math.inf) >= 1.0:
            self._logged_s[where] = now
            _log.error("%s: %s", where, detail)
        self.newest.append(f"{where}: {detail}")
        self.count += 1
        recorder = self._recorder()
        if recorder is not None:
            recorder.record_fault(where, detail)
