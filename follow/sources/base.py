"""The ``FrameSource`` protocol, its errors, and the newest-frame-wins hand-off slot."""

from __future__ import annotations

import threading
import time
from types import TracebackType
from typing import Any, Protocol, Self, runtime_checkable

import numpy as np

from follow.core.types import Frame

__all__ = [
    "FrameSource",
    "LatestFrameSlot",
    "SourceError",
    "SourceOpenError",
    "ThreadedSlotSource",
]


class SourceError(Exception):
    """A frame source failed."""


class SourceOpenError(SourceError):
    """A frame source could not be opened (missing file or folder, no images, bad device)."""


@runtime_checkable
class FrameSource(Protocol):
    """A camera-like source: a context manager that captures in its own thread.

    ``latest()`` peeks at the newest frame; ``next_frame(timeout_s)`` waits for one
    newer than the last returned. A frame replaced before anyone took it is counted
    in ``dropped``. ``stalled(now_s)`` (monotonic seconds) is true when no new frame
    came within the source's stall bound. ``ended`` is true once a finite source
    (a file without looping, a folder) has delivered its last frame.
    """

    def __enter__(self) -> FrameSource: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...

    def latest(self) -> Frame | None:
        """The newest frame, or None before the first."""
        ...

    def next_frame(self, timeout_s: float) -> Frame | None:
        """Wait for a frame newer than the last one returned; None on timeout or end."""
        ...

    @property
    def dropped(self) -> int:
        """Frames replaced by a newer one before they were taken."""
        ...

    @property
    def frames_captured(self) -> int:
        """Frames captured so far."""
        ...

    @property
    def ended(self) -> bool:
        """Whether a finite source has delivered its last frame."""
        ...

    def stalled(self, now_s: float) -> bool:
        """Whether no new frame arrived within the stall bound before ``now_s``."""
        ...


class LatestFrameSlot:
    """A one-frame hand-off between a capture thread and its consumers (newest wins)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self._taken = True
        self._last_returned_index = -1
        self._count = 0
        self._dropped = 0
        self._closed = False
        self._created_s = time.monotonic()
        self._last_put_s: float | None = None

    def put(self, image_bgr: np.ndarray, t_capture_s: float) -> Frame:
        """Publish a new frame (index = capture count); the one it replaces may be dropped."""
        with self._cond:
            frame = Frame(index=self._count, t_capture_s=t_capture_s, image_bgr=image_bgr)
            if not self._taken:
                self._dropped += 1
            self._frame, self._taken = frame, False
            self._count += 1
            self._last_put_s = time.monotonic()
            self._cond.notify_all()
            return frame

    def latest(self) -> Frame | None:
        """The newest frame (marked taken), or None."""
        with self._cond:
            return self._take()

    def wait_newer(self, timeout_s: float) -> Frame | None:
        """Wait for a frame newer than the last one returned; None on timeout or close."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not self._closed and (
                self._frame is None or self._frame.index <= self._last_returned_index
            ):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            if self._frame is None or self._frame.index <= self._last_returned_index:
                return None
            return self._take()

    def _take(self) -> Frame | None:
        frame = self._frame
        if frame is not None:
            self._taken = True
            self._last_returned_index = max(self._last_returned_index, frame.index)
        return frame

    def close(self) -> None:
        """Wake every waiter; later waits return at once."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def count(self) -> int:
        """Frames put so far."""
        return self._count

    @property
    def dropped(self) -> int:
        """Frames replaced before they were taken."""
        return self._dropped

    def seconds_since_frame(self, now_s: float) -> float:
        """Seconds from the last frame (or from creation, before the first) to ``now_s``."""
        last = self._last_put_s if self._last_put_s is not None else self._created_s
        return now_s - last


class ThreadedSlotSource:
    """What every frame source shares: a capture thread feeding a ``LatestFrameSlot``.

    Subclasses set ``config`` (with ``stall_timeout_s``), implement ``start`` (which
    starts ``self._thread``) and ``ended``, and override what differs.
    """

    config: Any

    def __init__(self) -> None:
        self._slot = LatestFrameSlot()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def start(self) -> None:
        """Open the source and start its thread."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop the thread (and wake any waiting consumer)."""
        self._stop.set()
        self._slot.close()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def latest(self) -> Frame | None:
        """The newest frame, or None before the first."""
        return self._slot.latest()

    def next_frame(self, timeout_s: float) -> Frame | None:
        """Wait for a frame newer than the last returned; None on timeout or end."""
        return self._slot.wait_newer(timeout_s)

    @property
    def dropped(self) -> int:
        """Frames replaced before they were taken."""
        return self._slot.dropped

    @property
    def frames_captured(self) -> int:
        """Frames captured so far."""
        return self._slot.count

    def stalled(self, now_s: float) -> bool:
        """No new frame for longer than ``config.stall_timeout_s``."""
        return self._slot.seconds_since_frame(now_s) > self.config.stall_timeout_s
