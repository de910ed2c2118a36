"""Write a ``.tlog``: MAVLink v2 frames each prefixed by a big-endian microsecond timestamp."""

from __future__ import annotations

import os
import struct
import time
from pathlib import Path
from types import TracebackType
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink_dialect

__all__ = ["TlogWriter"]

_TIMESTAMP = struct.Struct(">Q")


class TlogWriter:
    """Append MAVLink messages to a ``.tlog`` that pymavlink and ground stations read.

    Each record is the 8-byte big-endian Unix time in microseconds followed by the
    packed frame. The file is flushed to the OS at least every ``flush_interval_s`` of
    writes (so a killed process loses at most that much) and fsynced every
    ``fsync_interval_s`` (0 disables fsync). Sequence numbers run per source system and
    component.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        flush_interval_s: float = 0.25,
        fsync_interval_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._flush_interval_s = flush_interval_s
        self._fsync_interval_s = fsync_interval_s
        self._sources: dict[tuple[int, int], Any] = {}
        self._last_flush = time.monotonic()
        self._last_fsync = self._last_flush
        self.bytes_written = 0
        self.messages_written = 0

    def _source(self, system_id: int, component_id: int) -> Any:
        key = (system_id, component_id)
        mav = self._sources.get(key)
        if mav is None:
            mav = mavlink_dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
            self._sources[key] = mav
        return mav

    def write(
        self,
        message: Any,
        t_unix_s: float | None = None,
        *,
        system_id: int = 1,
        component_id: int = 1,
    ) -> int:
        """Pack ``message`` as sent by (system_id, component_id) and append it; returns bytes."""
        mav = self._source(system_id, component_id)
        frame = message.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        t = time.time() if t_unix_s is None else t_unix_s
        record = _TIMESTAMP.pack(max(0, round(t * 1e6))) + frame
        self._file.write(record)
        self.bytes_written += len(record)
        self.messages_written += 1
        self.flush_if_due()
        return len(record)

    def flush_if_due(self) -> None:
        """Flush (and fsync) when the configured intervals have passed."""
        now = time.monotonic()
        if now - self._last_flush >= self._flush_interval_s:
            self.flush(
                fsync=bool(self._fsync_interval_s)
                and now - self._last_fsync >= self._fsync_interval_s
            )

    def flush(self, fsync: bool = False) -> None:
        """Hand buffered records to the OS; with ``fsync`` also to the disk."""
        if self._file.closed:
            return
        self._file.flush()
        now = time.monotonic()
        self._last_flush = now
        if fsync:
            os.fsync(self._file.fileno())
            self._last_fsync = now

    def close(self) -> None:
        """Flush, fsync and close the file."""
        if not self._file.closed:
            self.flush(fsync=True)
            self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
