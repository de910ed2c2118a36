"""The tracking worker: runs a tracker in its own thread, on the newest frame only.

Inference never runs on the event loop. Frames arrive through a ``LatestSlot``, so a
slow tracker skips frames (counted) instead of queueing them. A selection initialises
the tracker on the frame the operator chose; results carry a ``generation`` number so
that results of a cancelled or replaced target are recognised and ignored.
"""

from __future__ import annotations

import concurrent.futures
import logging
import math
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from follow.app.latest import LatestSlot
from follow.app.priority import lower_this_thread
from follow.core.types import Frame, TrackUpdate

__all__ = ["FrameTracker", "TrackingStats", "TrackingWorker"]

_log = logging.getLogger(__name__)

_MAX_FAILURE_NOTES = 10  # failures described between two reads (all are counted)
_NO_BOX = (math.nan, math.nan, math.nan, math.nan)


class _Result(Protocol):
    @property
    def box_xywh(self) -> tuple[float, float, float, float]: ...
    @property
    def score(self) -> float: ...
    @property
    def lost(self) -> bool: ...


class FrameTracker(Protocol):
    """What the worker drives: ``init`` on a frame and a box, then ``update`` per frame.

    A tracker may also have ``recentre(centre_xy_px)``: search around that pixel from the
    next frame on (``TrackingWorker.recentre``; SiamAPN's has it).
    """

    def init(self, frame: Frame, box_xywh_px: tuple[float, float, float, float]) -> None:
        """Start tracking the box on this frame."""

    def update(self, frame: Frame) -> _Result:
        """Track on a new frame."""


@dataclass(frozen=True)
class TrackingStats:
    """Throughput and latency of the tracker over the recent window."""

    fps: float
    infer_ms_p50: float
    infer_ms_p95: float
    frames_skipped: int
    updates: int


@dataclass
class _Select:
    frame: Frame
    box_xywh_px: tuple[float, float, float, float]
    future: concurrent.futures.Future[int]


def implausible_box(
    box_xywh: tuple[float, float, float, float], width_px: int, height_px: int
) -> str | None:
    """Why a tracker's box cannot be a target in a ``width_px`` x ``height_px`` frame (not
    finite, no size, larger than twice the frame, or centred off the frame), or None."""
    x, y, w, h = box_xywh
    if not all(math.isfinite(v) for v in box_xywh):
        return f"non-finite box {box_xywh}"
    if w <= 0 or h <= 0:
        return f"box of size {w:g}x{h:g}"
    if w > 2 * width_px or h > 2 * height_px:
        return f"box {w:g}x{h:g} px larger than twice the frame"
    cx, cy = x + w / 2, y + h / 2
    if not (0 <= cx <= width_px and 0 <= cy <= height_px):
        return f"box centred off the frame at ({cx:g}, {cy:g})"
    return None


def _box4(box: tuple[float, ...] | list[float] | np.ndarray) -> tuple[float, float, float, float]:
    x, y, w, h = (float(v) for v in box)
    return (x, y, w, h)


class TrackingWorker:
    """Runs ``tracker`` in a dedicated thread on the newest submitted frame."""

    def __init__(
        self,
        tracker: FrameTracker,
        clock: Callable[[], float] = time.monotonic,
        nice: int = 0,
    ) -> None:
        """``nice``: niceness the worker thread (and the inference threads it starts) adds."""
        self._nice = nice
        self._tracker = tracker
        self._clock = clock
        self._frames: LatestSlot[Frame] = LatestSlot()
        self.results: LatestSlot[TrackUpdate] = LatestSlot()
        self._lock = threading.Lock()
        self._pending_select: _Select | None = None
        self._pending_recentre: tuple[int, tuple[float, float]] | None = None
        self._generation = 0
        self._active = False
        self._stop = threading.Event()
        self._infer_ms: deque[float] = deque(maxlen=120)
        self._done_t: deque[float] = deque(maxlen=120)
        self._updates = 0
        self._failures = 0  # tracker.update exceptions, all of them
        self._failures_read = 0
        self._failure_notes: list[str] = []
        self._thread = threading.Thread(target=self._run, name="tracking", daemon=True)

    # -- control, from any thread ---------------------------------------------------
    def start(self) -> None:
        """Start the worker thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the worker thread and wait for it."""
        self._stop.set()
        self._frames.close()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def submit(self, frame: Frame) -> None:
        """Offer a frame; an unprocessed older frame is dropped."""
        self._frames.put(frame)

    def select(
        self, frame: Frame, box_xywh_px: tuple[float, float, float, float]
    ) -> concurrent.futures.Future[int]:
        """Ask to (re)initialise on ``frame``; the future gives the new generation or the
        tracker's error."""
        fut: concurrent.futures.Future[int] = concurrent.futures.Future()
        with self._lock:
            if self._pending_select is not None:
                self._pending_select.future.set_exception(RuntimeError("superseded"))
            self._pending_select = _Select(frame, box_xywh_px, fut)
        self._frames.put(frame)  # wake the worker
        return fut

    @property
    def can_recentre(self) -> bool:
        """Whether the tracker can be sent to search elsewhere (``recentre``)."""
        return callable(getattr(self._tracker, "recentre", None))

    def recentre(self, centre_xy_px: tuple[float, float]) -> bool:
        """Ask the tracker to search around ``centre_xy_px`` from its next frame on.

        False (and nothing asked) when the tracker cannot, no target is tracked or the
        pixel is not finite. A newer request replaces one not yet carried out.
        """
        if not self.can_recentre or not all(math.isfinite(v) for v in centre_xy_px):
            return False
        with self._lock:
            if not self._active:
                return False
            self._pending_recentre = (self._generation, centre_xy_px)
        return True

    def cancel(self) -> int:
        """Stop tracking; results of the old target are ignored from now on."""
        with self._lock:
            self._active = False
            self._generation += 1
            return self._generation

    @property
    def failures(self) -> int:
        """How many ``tracker.update`` calls raised so far."""
        return self._failures

    def pop_failures(self) -> list[str]:
        """The tracker failures since the last call: up to 10 described, then a count."""
        with self._lock:
            notes, self._failure_notes = self._failure_notes, []
            new = self._failures - self._failures_read
            self._failures_read = self._failures
        if new > len(notes):
            notes.append(f"{new - len(notes)} more update failures")
        return notes

    @property
    def generation(self) -> int:
        """The generation of the current target (results of others are stale)."""
        return self._generation

    @property
    def active(self) -> bool:
        """Whether a target is being tracked."""
        return self._active

    def stats(self) -> TrackingStats:
        """Recent tracker fps and inference latency."""
        infer = list(self._infer_ms)
        done = list(self._done_t)
        span_s = done[-1] - done[0] if len(done) >= 2 else 0.0
        fps = (len(done) - 1) / span_s if span_s > 0.0 else 0.0
        return TrackingStats(
            fps=fps,
            infer_ms_p50=statistics.median(infer) if infer else 0.0,
            infer_ms_p95=float(np.percentile(infer, 95)) if infer else 0.0,
            frames_skipped=self._frames.dropped,
            updates=self._updates,
        )

    # -- the worker thread -------------------------------------------------------------
    def _run(self) -> None:
        lower_this_thread(self._nice)
        while not self._stop.is_set():
            frame = self._frames.wait_take(0.1)
            with self._lock:
                pending, self._pending_select = self._pending_select, None
                recentre, self._pending_recentre = self._pending_recentre, None
            if pending is not None:
                self._do_select(pending)
                continue
            if recentre is not None and recentre[0] == self._generation and self._active:
                self._do_recentre(recentre[1])
            if frame is None or not self._active:
                continue
            self._do_update(frame)

    def _do_recentre(self, centre_xy_px: tuple[float, float]) -> None:
        recentre = getattr(self._tracker, "recentre", None)
        try:
            assert recentre is not None
            recentre(centre_xy_px)
        except Exception as exc:  # counted and reported, never kills the worker
            _log.exception("tracker recentre failed")
            self._note_failure(f"recentre failed: {exc!r}")

    def _do_select(self, sel: _Select) -> None:
        try:
            self._tracker.init(sel.frame, sel.box_xywh_px)
        except Exception as exc:  # reported to the requester, never kills the worker
            sel.future.set_exception(exc)
            return
        with self._lock:
            self._generation += 1
            self._active = True
            generation = self._generation
        sel.future.set_result(generation)

    def _do_update(self, frame: Frame) -> None:
        generation = self._generation
        t0 = self._clock()
        try:
            result = self._tracker.update(frame)
        except Exception as exc:
            _log.exception("tracker update failed on frame %d", frame.index)
            self._note_failure(f"update failed on frame {frame.index}: {exc!r}")
            if generation == self._generation:  # a failed frame is a lost frame, at once
                self._put(generation, frame, t0, _NO_BOX, 0.0, True)
            return
        if generation != self._generation:
            return  # target cancelled or replaced meanwhile
        t1 = self._clock()
        self._infer_ms.append((t1 - t0) * 1000.0)
        self._done_t.append(t1)
        self._updates += 1
        box, score, lost = _box4(result.box_xywh), float(result.score), bool(result.lost)
        implausible = implausible_box(box, frame.width_px, frame.height_px)
        if implausible is not None or not math.isfinite(score):
            why = implausible or f"score {score}"
            self._note_failure(f"frame {frame.index}: {why}: treated as lost")
            score, lost = 0.0, True
        self._put(generation, frame, t0, box, score, lost, t1)

    def _note_failure(self, note: str) -> None:
        """Count a tracker failure; describe it while fewer than 10 wait to be read."""
        with self._lock:
            self._failures += 1
            if len(self._failure_notes) < _MAX_FAILURE_NOTES:
                self._failure_notes.append(note)

    def _put(
        self,
        generation: int,
        frame: Frame,
        t0: float,
        box: tuple[float, float, float, float],
        score: float,
        lost: bool,
        t1: float | None = None,
    ) -> None:
        t1 = self._clock() if t1 is None else t1
        self.results.put(
            TrackUpdate(
                generation=generation,
                frame_index=frame.index,
                t_capture_s=frame.t_capture_s,
                t_result_s=t1,
                box_xywh=box,
                score=score,
                lost=lost,
                infer_ms=(t1 - t0) * 1000.0,
            )
        )
