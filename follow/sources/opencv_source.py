"""``OpenCVSource``: a device, a video file, RTSP or a UDP/RTP stream via ``cv2.VideoCapture``.

Capture runs in its own thread and hands frames over through a ``LatestFrameSlot``
(newest wins, drops counted). A file is paced at its own frame rate unless
``realtime`` is off, and restarts at its end with ``loop``. A stream or device that
fails to open, stops delivering or errors is released and reopened with exponential
backoff (``reopen_backoff_s`` doubling up to 16 times that); ``stalled(now_s)``
reports a gap longer than ``stall_timeout_s`` meanwhile.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import cv2

from follow.config import OpenCVSourceConfig
from follow.sources.base import SourceOpenError, ThreadedSlotSource

__all__ = ["OpenCVSource", "is_file_uri"]

_log = logging.getLogger(__name__)

_BACKENDS = {
    "any": cv2.CAP_ANY,
    "ffmpeg": cv2.CAP_FFMPEG,
    "gstreamer": cv2.CAP_GSTREAMER,
    "v4l2": cv2.CAP_V4L2,
}
_MAX_BACKOFF_FACTOR = 16.0


def is_file_uri(uri: int | str) -> bool:
    """True for a path to a file (not a device index, URL or GStreamer pipeline)."""
    return isinstance(uri, str) and "://" not in uri and "!" not in uri


class OpenCVSource(ThreadedSlotSource):
    """A ``FrameSource`` over ``cv2.VideoCapture``; see the module docstring."""

    def __init__(self, config: OpenCVSourceConfig) -> None:
        self.config = config
        self.is_file = is_file_uri(config.uri)
        super().__init__()
        self._ended = False
        self.opens = 0
        self.open_failures = 0
        self.reopens = 0
        self.last_error: str | None = None

    # ---- lifecycle -------------------------------------------------------------

    def start(self) -> None:
        """Start the capture thread; a file that is missing or unreadable raises at once."""
        if self._thread is not None:
            return
        first: cv2.VideoCapture | None = None
        if self.is_file:
            path = Path(str(self.config.uri))
            if not path.is_file():
                raise SourceOpenError(f"video file not found: {path}")
            first = self._open()
            if first is None:
                raise SourceOpenError(f"OpenCV cannot read video file {path}")
        self._thread = threading.Thread(
            target=self._run, args=(first,), name="opencv-capture", daemon=True
        )
        self._thread.start()

    # ---- FrameSource -----------------------------------------------------------

    @property
    def ended(self) -> bool:
        """Whether a file without ``loop`` has been read to its end."""
        return self._ended

    def stalled(self, now_s: float) -> bool:
        """No new frame for longer than ``stall_timeout_s`` (also true after the end)."""
        return self._slot.seconds_since_frame(now_s) > self.config.stall_timeout_s

    # ---- capture thread --------------------------------------------------------

    def _open(self) -> cv2.VideoCapture | None:
        cfg = self.config
        api = _BACKENDS[cfg.backend]
        source: int | str = cfg.uri if isinstance(cfg.uri, int) else str(cfg.uri)
        params: list[int] = []
        if not self.is_file and cfg.backend in ("any", "ffmpeg"):
            timeout_ms = int(max(cfg.stall_timeout_s, 0.5) * 1000)
            params = [
                cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
                max(timeout_ms, 2000),
                cv2.CAP_PROP_READ_TIMEOUT_MSEC,
                timeout_ms,
            ]
        cap = cv2.VideoCapture(source, api, params) if params else cv2.VideoCapture(source, api)
        if not cap.isOpened():
            cap.release()
            self.open_failures += 1
            self.last_error = f"cannot open {source!r}"
            return None
        if cfg.width_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, cfg.width_px)
        if cfg.height_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cfg.height_px)
        if cfg.fps is not None and not self.is_file:
            cap.set(cv2.CAP_PROP_FPS, cfg.fps)
        self.opens += 1
        return cap

    def _frame_period_s(self, cap: cv2.VideoCapture) -> float:
        if not (self.is_file and self.config.realtime):
            return 0.0
        fps = self.config.fps or cap.get(cv2.CAP_PROP_FPS)
        return 1.0 / fps if fps and 0 < fps < 1000 else 1.0 / 30.0

    def _run(self, cap: cv2.VideoCapture | None) -> None:
        backoff_s = self.config.reopen_backoff_s
        try:
            while not self._stop.is_set():
                if cap is None:
                    cap = self._open()
                if cap is None:
                    _log.warning("%s; retrying in %.1f s", self.last_error, backoff_s)
                    self._stop.wait(backoff_s)
                    backoff_s = min(
                        backoff_s * 2, self.config.reopen_backoff_s * _MAX_BACKOFF_FACTOR
                    )
                    continue
                delivered = self._read_until_failure(cap)
                cap.release()
                cap = None
                if delivered:
                    backoff_s = self.config.reopen_backoff_s
                if self._stop.is_set():
                    break
                if self.is_file:
                    if not self.config.loop:
                        self._ended = True
                        break
                    continue
                self.reopens += 1
                self.last_error = "stream stopped delivering frames"
                _log.warning("%s: %s; reopening", self.config.uri, self.last_error)
                self._stop.wait(backoff_s)
        finally:
            if cap is not None:
                cap.release()
            if self._ended:
                self._slot.close()

    def _read_until_failure(self, cap: cv2.VideoCapture) -> int:
        period_s = self._frame_period_s(cap)
        next_due = time.monotonic()
        delivered = 0
        while not self._stop.is_set():
            ok, image = cap.read()
            if not ok or image is None:
                return delivered
            self._slot.put(image, time.monotonic())
            delivered += 1
            if period_s > 0:
                next_due += period_s
                delay = next_due - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
                else:
                    next_due = time.monotonic()
        return delivered
