"""What the recorder's queue carries, and the sink protocol that writes it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

__all__ = ["ItemKind", "RecordItem", "RecordingSink"]


class ItemKind:
    """Names of the item kinds (also the keys of the counts in ``recording.json``)."""

    START = "start"
    FRAME = "frame"
    RESULT = "result"
    TELEMETRY = "telemetry"
    SETPOINT = "setpoint"
    EVENT = "event"


@dataclass(frozen=True)
class RecordItem:
    """One queued thing to record, stamped with the caller's monotonic time."""

    kind: str
    t_s: float
    payload: Any


class RecordingSink(Protocol):
    """Writes items; called only from the recorder's writer thread."""

    def open(self) -> None:
        """Create the files."""
        ...

    def write(self, item: RecordItem) -> None:
        """Write one item (buffered)."""
        ...

    def flush(self, fsync: bool) -> None:
        """Hand buffered data to the OS (and to the disk with ``fsync``)."""
        ...

    def bytes_on_disk(self) -> int:
        """Bytes the recording uses so far."""
        ...

    def close(self) -> None:
        """Flush and close everything so that it is readable."""
        ...
