"""``FolderSource``: the images of a folder in name order, paced at ``fps`` or pulled.

Paced (the default), a thread loads the images at ``config.fps`` into a
``LatestFrameSlot`` (newest wins, drops counted). Unpaced (``paced=False``), there is
no thread: each ``next_frame`` loads the next image at once, as fast as it is asked
for, and nothing is dropped.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from follow.config import FolderSourceConfig
from follow.core.types import Frame
from follow.sources.base import SourceOpenError, ThreadedSlotSource

__all__ = ["FolderSource"]

_log = logging.getLogger(__name__)


class FolderSource(ThreadedSlotSource):
    """A ``FrameSource`` over an image folder; see the module docstring."""

    def __init__(self, config: FolderSourceConfig, *, paced: bool = True) -> None:
        self.config = config
        self.paced = paced
        self.paths: list[Path] = []
        self.unreadable = 0
        super().__init__()
        self._cursor = 0
        self._ended = False

    def start(self) -> None:
        """List the images (raising ``SourceOpenError`` if none) and start pacing."""
        folder = Path(self.config.path)
        if not folder.is_dir():
            raise SourceOpenError(f"image folder not found: {folder}")
        self.paths = sorted(p for p in folder.glob(self.config.pattern) if p.is_file())
        if not self.paths:
            raise SourceOpenError(f"no images matching {self.config.pattern!r} in {folder}")
        if self.paced and self._thread is None:
            self._thread = threading.Thread(target=self._run, name="folder-source", daemon=True)
            self._thread.start()

    def next_frame(self, timeout_s: float) -> Frame | None:
        """Paced: wait for a newer frame. Unpaced: load the next image now."""
        if self.paced:
            return self._slot.wait_newer(timeout_s)
        image = self._load_next()
        if image is None:
            return None
        self._slot.put(image, time.monotonic())
        return self._slot.latest()

    @property
    def ended(self) -> bool:
        """Whether the last image was delivered (never with ``loop``)."""
        return self._ended

    def stalled(self, now_s: float) -> bool:
        """Paced: no frame within ``stall_timeout_s``. Unpaced sources never stall."""
        if not self.paced:
            return False
        return self._slot.seconds_since_frame(now_s) > self.config.stall_timeout_s

    def _load_next(self) -> np.ndarray | None:
        while not self._ended:
            if self._cursor >= len(self.paths):
                if not self.config.loop:
                    self._ended = True
                    self._slot.close()
                    return None
                self._cursor = 0
            path = self.paths[self._cursor]
            self._cursor += 1
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is not None:
                return image
            self.unreadable += 1
            _log.warning("skipping unreadable image %s", path)
            if self.unreadable >= len(self.paths) and self.frames_captured == 0:
                self._ended = True
                self._slot.close()
        return None

    def _run(self) -> None:
        period_s = 1.0 / self.config.fps
        next_due = time.monotonic()
        while not self._stop.is_set():
            image = self._load_next()
            if image is None:
                return
            self._slot.put(image, time.monotonic())
            next_due += period_s
            delay = next_due - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_due = time.monotonic()
