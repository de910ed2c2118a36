"""A frame's capture time as an operator's ``frame_ts`` (wall clock) and back.

Frames carry their capture time on the monotonic clock; operators see, and send back,
the same instant on the wall clock (seconds since the epoch), which other machines share.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["frame_ts_of", "monotonic_of"]


def frame_ts_of(t_monotonic_s: float, wall_s: Callable[[], float] = time.time) -> float:
    """A monotonic capture time as a ``frame_ts`` on the ``wall_s`` clock."""
    return wall_s() - (time.monotonic() - t_monotonic_s)


def monotonic_of(frame_ts: float, wall_s: Callable[[], float] = time.time) -> float:
    """A ``frame_ts`` on the ``wall_s`` clock back on the monotonic clock."""
    return time.monotonic() - (wall_s() - frame_ts)
