"""Keep the control loop ahead of the heavy threads on a busy CPU.

The event loop thread sends the setpoints; the tracking and frame threads do the heavy
work. Linux schedules each thread on its own, so the heavy ones run at a higher
niceness (lower priority) than the loop: under load the scheduler gives the loop its CPU
first. Threads a thread starts inherit its niceness, PyTorch's inference threads
included (they start on the tracker's first inference, in the tracking thread).
"""

from __future__ import annotations

import logging
import os
import sys
import threading

__all__ = ["GIL_SWITCH_INTERVAL_S", "lower_this_thread"]

_log = logging.getLogger(__name__)

GIL_SWITCH_INTERVAL_S = 0.002
"""How soon a thread holding the interpreter lock hands it to a waiting one (Python's
default is 5 ms): the control loop waits at most about this long for it."""


def lower_this_thread(by: int) -> bool:
    """Add ``by`` to the calling thread's niceness; False where the OS does not allow it."""
    if by <= 0 or not sys.platform.startswith("linux"):
        return False
    tid = threading.get_native_id()
    try:
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + by))
    except OSError as exc:
        _log.info("thread %s keeps its priority: %s", threading.current_thread().name, exc)
        return False
    return True
