"""A single-slot, thread-safe hand-off where the newest item wins."""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")

__all__ = ["LatestSlot"]


class LatestSlot(Generic[T]):
    """Holds at most one item. ``put`` replaces an unconsumed item and counts it dropped.

    Producers never block; a consumer either polls with ``take`` or waits with
    ``wait_take``. Queued frames are latency, so nothing older than the newest survives.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: T | None = None
        self._has_item = False
        self._closed = False
        self.put_count = 0
        self.dropped = 0

    def put(self, item: T) -> None:
        """Offer an item; an item nobody took yet is dropped and counted."""
        with self._cond:
            if self._has_item:
                self.dropped += 1
            self._item = item
            self._has_item = True
            self.put_count += 1
            self._cond.notify_all()

    def take(self) -> T | None:
        """Return and clear the item, or None when empty."""
        with self._cond:
            if not self._has_item:
                return None
            item, self._item, self._has_item = self._item, None, False
            return item

    def wait_take(self, timeout_s: float) -> T | None:
        """Wait up to ``timeout_s`` for an item; None on timeout or after ``close``."""
        with self._cond:
            if not self._has_item and not self._closed:
                self._cond.wait(timeout_s)
            if not self._has_item:
                return None
            item, self._item, self._has_item = self._item, None, False
            return item

    def close(self) -> None:
        """Wake every waiter; later waits return at once."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
