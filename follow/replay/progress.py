"""A progress bar on stderr: redrawn in place on a terminal, plain lines otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """``update(done)`` as work proceeds, ``close()`` at the end (prints the rate)."""

    def __init__(
        self, total: int, label: str, stream: TextIO | None = None, enabled: bool = True
    ) -> None:
        self.total = max(0, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start_s = time.monotonic()
        self._last_draw_s = -1.0
        self._last_decile = -1
        self.done = 0

    def update(self, done: int) -> None:
        """Report ``done`` items finished."""
        self.done = done
        if not self.enabled:
            return
        now = time.monotonic()
        if self._tty:
            if now - self._last_draw_s >= 0.1 or done >= self.total:
                self._last_draw_s = now
                self.stream.write("\r" + self._line(now))
                self.stream.flush()
            return
        decile = 10 * done // self.total if self.total else 10
        if decile != self._last_decile:
            self._last_decile = decile
            self.stream.write(self._line(now) + "\n")
            self.stream.flush()

    def _line(self, now: float) -> str:
        frac = min(1.0, self.done / self.total) if self.total else 1.0
        filled = round(30 * frac)
        rate = self.done / max(now - self._start_s, 1e-9)
        return (
            f"{self.label} [{'#' * filled}{'.' * (30 - filled)}] "
            f"{100 * frac:3.0f}% {self.done}/{self.total} ({rate:.0f}/s)"
        )

    def close(self) -> None:
        """Finish the bar's line."""
        if self.enabled and self._tty:
            self.stream.write("\r" + self._line(time.monotonic()) + "\n")
            self.stream.flush()
