"""A one-line progress display and the CSV scalar log of a training run."""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path
from typing import Any, TextIO

__all__ = ["CsvLog", "ProgressLine"]


class ProgressLine:
    """``[####....] step/total`` with loss, pairs/s and ETA on stderr.

    On a terminal the line is redrawn in place; otherwise a line is printed at most
    every ``min_interval_s`` seconds (for log files).
    """

    def __init__(
        self, enabled: bool = True, stream: TextIO | None = None, min_interval_s: float = 10.0
    ):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_interval_s = 0.0 if self.tty else min_interval_s
        self._last = 0.0
        self._rate: float | None = None

    def update(self, done: int, total: int, epoch: int, loss: float, pairs_per_s: float) -> None:
        """Show progress after ``done`` of ``total`` steps."""
        if not self.enabled:
            return
        self._rate = pairs_per_s if self._rate is None else 0.9 * self._rate + 0.1 * pairs_per_s
        now = time.monotonic()
        if now - self._last < self.min_interval_s and done < total:
            return
        self._last = now
        width = 24
        filled = int(width * done / max(total, 1))
        line = (
            f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} epoch {epoch} "
            f"loss {loss:.4f} {self._rate:.2f} pairs/s"
        )
        end = "\r" if self.tty else "\n"
        self.stream.write(line + end)
        self.stream.flush()

    def close(self) -> None:
        """End the in-place line."""
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


class CsvLog:
    """Append-only CSV of scalars; the header is written once, columns fixed by the first row."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fields: list[str] | None = None
        if path.is_file() and path.stat().st_size > 0:
            with path.open(newline="") as fh:
                self._fields = next(csv.reader(fh), None)

    def write(self, row: dict[str, Any]) -> None:
        """Append one row."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = self._fields is None
        if self._fields is None:
            self._fields = list(row)
        with self.path.open("a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self._fields, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow(row)
