"""Blocking MAVSDK calls on daemon threads.

MAVSDK's action and offboard calls block until the vehicle answers or MAVSDK gives up,
and a call in flight when the vehicle goes away was seen to block for minutes. On
asyncio's default executor such a call keeps the process from exiting (its threads are
joined at exit), so ``follow run`` could not stop after SIGTERM. This executor's threads
are daemons: the process exits whatever a stuck call is doing.
"""

from __future__ import annotations

import concurrent.futures
import queue
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["DaemonExecutor"]


class DaemonExecutor(concurrent.futures.ThreadPoolExecutor):
    """A thread pool of daemon threads (grown on demand up to ``max_workers``).

    A ``ThreadPoolExecutor`` by type only (asyncio's default executor must be one in
    Python 3.11): ``submit`` and ``shutdown`` are its own, and the base class starts no
    thread.
    """

    def __init__(self, max_workers: int = 8, name: str = "mavsdk-call") -> None:
        super().__init__(max_workers=1)
        self._most = max_workers
        self._prefix = name
        self._calls: queue.SimpleQueue[
            tuple[concurrent.futures.Future[Any], Callable[[], Any]] | None
        ]
        self._calls = queue.SimpleQueue()
        self._daemons: list[threading.Thread] = []
        self._idle_daemons = 0
        self._pool_lock = threading.Lock()
        self._closed = False

    def submit(
        self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any
    ) -> concurrent.futures.Future[Any]:
        """Run ``fn(*args, **kwargs)`` on a daemon thread."""
        future: concurrent.futures.Future[Any] = concurrent.futures.Future()
        with self._pool_lock:
            if self._closed:
                raise RuntimeError("the executor is shut down")
            if self._idle_daemons > 0:
                self._idle_daemons -= 1  # an idle thread takes it
            elif len(self._daemons) < self._most:
                thread = threading.Thread(
                    target=self._run, name=f"{self._prefix}-{len(self._daemons)}", daemon=True
                )
                self._daemons.append(thread)
                thread.start()
            # else: every thread is busy; the call waits for the first to finish
        self._calls.put((future, lambda: fn(*args, **kwargs)))
        return future

    def _run(self) -> None:
        while True:
            item = self._calls.get()
            if item is None:
                return
            future, call = item
            if future.set_running_or_notify_cancel():
                try:
                    future.set_result(call())
                except BaseException as exc:  # handed to the awaiting coroutine
                    future.set_exception(exc)
            with self._pool_lock:
                self._idle_daemons += 1

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop the idle threads; a thread stuck in a call is left to the process's exit."""
        with self._pool_lock:
            self._closed = True
            threads = list(self._daemons)
        for _ in threads:
            self._calls.put(None)
        if wait:
            for thread in threads:
                thread.join(timeout=0.5)
