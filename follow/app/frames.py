"""The frame pump: a thread that moves frames from the source to the tracker and the taps.

It keeps a short history of recent frames, so that an operator's selection made on a
frame seen a moment ago initialises the tracker on that very frame (``frame_near``).
"""

from __future__ import annotations

import bisect
import logging
import threading
import time
from collections import deque
from collections.abc import Callable

from follow.app.priority import lower_this_thread
from follow.core.types import Frame
from follow.sources import FrameSource

__all__ = ["FramePump"]

_log = logging.getLogger(__name__)


class FramePump:
    """Pulls frames from ``source`` and hands each to every consumer, newest first."""

    def __init__(
        self,
        source: FrameSource,
        consumers: list[Callable[[Frame], None]],
        history_s: float = 1.5,
        clock: Callable[[], float] = time.monotonic,
        nice: int = 0,
    ) -> None:
        """``nice``: niceness the pump thread adds (it runs the consumers)."""
        self._nice = nice
        self._source = source
        self._consumers = consumers
        self._history_s = history_s
        self._clock = clock
        self._lock = threading.Lock()
        self._history: deque[Frame] = deque()
        self._latest: Frame | None = None
        self._stop = threading.Event()
        self.frames = 0
        self.consumer_errors = 0
        self._thread = threading.Thread(target=self._run, name="frame-pump", daemon=True)

    def start(self) -> None:
        """Start the pump thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the pump thread and wait for it."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    @property
    def latest(self) -> Frame | None:
        """The newest frame pumped."""
        return self._latest

    def frame_near(self, t_capture_s: float | None) -> Frame | None:
        """The kept frame captured closest to ``t_capture_s`` (None: the newest)."""
        with self._lock:
            if not self._history:
                return None
            if t_capture_s is None:
                return self._history[-1]
            times = [f.t_capture_s for f in self._history]
            i = bisect.bisect_left(times, t_capture_s)
            candidates = [self._history[j] for j in (i - 1, i) if 0 <= j < len(self._history)]
            return min(candidates, key=lambda f: abs(f.t_capture_s - t_capture_s))

    def _run(self) -> None:
        lower_this_thread(self._nice)
        while not self._stop.is_set():
            frame = self._source.next_frame(0.2)
            if frame is None:
                continue
            self.frames += 1
            with self._lock:
                self._latest = frame
                self._history.append(frame)
                while self._history and frame.t_capture_s - self._history[0].t_capture_s > (
                    self._history_s
                ):
                    self._history.popleft()
            for consumer in self._consumers:
                try:
                    consumer(frame)
                except Exception:  # one broken tap must not stop the frames
                    self.consumer_errors += 1
                    _log.exception("frame consumer failed")
