"""Cancellation that a library lost, raised again.

On Python 3.11 ``asyncio.wait_for`` can swallow a cancellation that arrives as its inner
future completes (fixed in 3.12). aiomqtt waits for every publish with it, so a loop that
publishes could carry on after its task was cancelled and keep a ``TaskGroup`` (and the
app's shutdown) waiting for ever. Loops call :func:`raise_if_cancel_requested` after such
an await; our own waits use ``asyncio.timeout`` instead.
"""

from __future__ import annotations

import asyncio

__all__ = ["raise_if_cancel_requested"]


def raise_if_cancel_requested() -> None:
    """Raise ``CancelledError`` if this task has a cancellation request outstanding."""
    task = asyncio.current_task()
    if task is not None and task.cancelling():
        raise asyncio.CancelledError("cancellation requested (raised again after a lost one)")
