"""The flight recorder: a writer thread behind a bounded queue that never blocks the caller.

Every ``record_*`` call puts one item on a bounded queue with ``put_nowait`` and returns
at once: True when queued, False when dropped (queue full, too many frames queued, or
recording stopped). Drops are counted per kind and logged at a limited rate. The
writer thread writes through a sink (by default the flight folder's files), flushes
often, and stops recording, with a warning and a recorded reason, when the byte cap or
the minimum free disk space is reached. ``close()`` flushes and writes
``recording.json``.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import shutil
import threading
import time
from collections import Counter
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from follow.core.types import FollowState, Frame, GimbalCommand, Telemetry, VelocityCommand
from follow.recording.config import RecorderConfig
from follow.recording.folder import FlightFolder
from follow.recording.items import ItemKind, RecordingSink, RecordItem
from follow.recording.manifest import MANIFEST_JSON, RecorderStats, StopReason, write_manifest
from follow.recording.video import RecordingError

__all__ = ["Recorder"]

logger = logging.getLogger(__name__)

_CLOSE = object()


def _flight_name() -> str:
    return datetime.now(UTC).strftime("flight-%Y%m%dT%H%M%SZ")


def _unique_dir(root: Path, name: str) -> Path:
    candidate = root / name
    n = 1
    while candidate.exists():
        n += 1
        candidate = root / f"{name}-{n}"
    return candidate


class Recorder:
    """Records one flight into ``out_dir/<flight name>/`` from a writer thread.

    ``clock`` is the monotonic clock the caller's timestamps use (``Frame.t_capture_s``
    and the ``t_s`` arguments); wall-clock times are derived from it with the offset
    measured at start. ``config_snapshot`` (a mapping or a pydantic model) is saved as
    ``config.yaml``; ``weights_path`` is hashed into ``weights.json`` by the writer
    thread. ``sink`` replaces the flight-folder writer (for tests).
    Raises ``RecordingError`` only when the flight folder cannot be created.
    """

    def __init__(
        self,
        config: RecorderConfig,
        out_dir: str | Path,
        *,
        flight_name: str | None = None,
        config_snapshot: object | None = None,
        weights_path: str | Path | None = None,
        sink: RecordingSink | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config
        self._clock = clock
        self._t0_s = clock()
        self.clock_offset_s = time.time() - self._t0_s
        self._lock = threading.Lock()
        self._queued: Counter[str] = Counter()
        self._written: Counter[str] = Counter()
        self._dropped: Counter[str] = Counter()
        self._discarded = 0
        self._last_drop_warning_s = -float("inf")
        self._stop_reason: str | None = None
        self._stop_detail: str | None = None
        self._stopped = threading.Event()
        self._closed = False
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=config.queue_size)
        self._frame_slots = threading.BoundedSemaphore(config.max_queued_frames)
        self.flight_dir = _unique_dir(Path(out_dir), flight_name or _flight_name())
        self._thread: threading.Thread | None = None
        if not config.enabled:
            self._closed = True
            return
        try:
            self.flight_dir.mkdir(parents=True)
        except OSError as exc:
            raise RecordingError(
                f"cannot create the flight folder {self.flight_dir}: {exc}"
            ) from exc
        self._sink: RecordingSink = sink or FlightFolder(
            self.flight_dir, config, self.clock_offset_s, self._t0_s
        )
        self._started_unix_s = time.time()
        self._write_manifest(complete=False)
        self._put(RecordItem(ItemKind.START, self._t0_s, (config_snapshot, weights_path)))
        self._thread = threading.Thread(target=self._run, name="recorder-writer", daemon=True)
        self._thread.start()

    # ----- caller side: never blocks -------------------------------------------------

    def _put(self, item: RecordItem) -> bool:
        if self._closed or self._stopped.is_set():
            with self._lock:
                self._discarded += 1
            return False
        is_frame = item.kind == ItemKind.FRAME
        if is_frame and not self._frame_slots.acquire(blocking=False):
            self._drop(item.kind)
            return False
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            if is_frame:
                self._frame_slots.release()
            self._drop(item.kind)
            return False
        with self._lock:
            self._queued[item.kind] += 1
        return True

    def _drop(self, kind: str) -> None:
        now = time.monotonic()
        with self._lock:
            self._dropped[kind] += 1
            total = sum(self._dropped.values())
            warn = now - self._last_drop_warning_s >= self.config.drop_warning_interval_s
            if warn:
                self._last_drop_warning_s = now
        if warn:
            logger.warning("recorder queue full: %d items dropped so far", total)

    def _now(self, t_s: float | None) -> float:
        return self._clock() if t_s is None else float(t_s)

    def record_frame(self, frame: Frame, t_receive_s: float | None = None) -> bool:
        """Queue a camera frame (the image must not be modified afterwards)."""
        t_receive = self._now(t_receive_s)
        return self._put(RecordItem(ItemKind.FRAME, frame.t_capture_s, (frame, t_receive)))

    def record_result(
        self,
        frame_index: int,
        *,
        track: Any = None,
        estimate: Any = None,
        command: VelocityCommand | None = None,
        safe_command: VelocityCommand | None = None,
        state: FollowState | str | None = None,
        t_s: float | None = None,
        **extra: Any,
    ) -> bool:
        """Queue the per-frame results: tracker output, estimate, commands before/after safety."""
        payload = {
            "frame_index": frame_index,
            "track": track,
            "estimate": estimate,
            "command": command,
            "safe_command": safe_command,
            "state": state,
            **extra,
        }
        return self._put(RecordItem(ItemKind.RESULT, self._now(t_s), payload))

    def record_telemetry(
        self,
        telemetry: Telemetry,
        *,
        lat_deg: float | None = None,
        lon_deg: float | None = None,
        alt_msl_m: float | None = None,
        t_s: float | None = None,
    ) -> bool:
        """Queue telemetry for ``flight.tlog`` (HEARTBEAT, ATTITUDE, LOCAL/GLOBAL position).

        ``t_s`` (monotonic, default now) stamps the messages; ``telemetry.t_s`` is not used.
        """
        payload = (telemetry, lat_deg, lon_deg, alt_msl_m)
        return self._put(RecordItem(ItemKind.TELEMETRY, self._now(t_s), payload))

    def record_setpoint(
        self, command: VelocityCommand | GimbalCommand, t_s: float | None = None
    ) -> bool:
        """Queue a sent setpoint for ``flight.tlog``: a vehicle's velocity
        (SET_POSITION_TARGET_LOCAL_NED) or the gimbal's rates (GIMBAL_MANAGER_SET_PITCHYAW)."""
        return self._put(RecordItem(ItemKind.SETPOINT, self._now(t_s), command))

    def record_event(self, kind: str, t_s: float | None = None, **fields: Any) -> bool:
        """Queue an event for ``events.jsonl``: ``{"kind": kind, **fields}``."""
        return self._put(RecordItem(ItemKind.EVENT, self._now(t_s), {"kind": kind, **fields}))

    def record_transition(
        self, from_state: FollowState | str, to_state: FollowState | str, reason: str = "",
        t_s: float | None = None,
    ) -> bool:  # fmt: skip
        """Queue a state transition event."""
        return self.record_event(
            "state", t_s, from_state=from_state, to_state=to_state, reason=reason
        )

    def record_mqtt(
        self, direction: str, topic: str, payload: Any, t_s: float | None = None
    ) -> bool:
        """Queue an MQTT command (``direction="in"``) or reply/publication (``"out"``)."""
        return self.record_event("mqtt", t_s, direction=direction, topic=topic, payload=payload)

    def record_fault(self, fault: str, detail: str = "", t_s: float | None = None) -> bool:
        """Queue a fault event."""
        return self.record_event("fault", t_s, fault=fault, detail=detail)

    @property
    def stopped(self) -> bool:
        """True once recording stopped on a bound or an error."""
        return self._stopped.is_set()

    def stats(self) -> RecorderStats:
        """A snapshot of the counts."""
        with self._lock:
            return RecorderStats(
                queued=dict(self._queued),
                written=dict(self._written),
                dropped=dict(self._dropped),
                discarded_after_stop=self._discarded,
                stop_reason=self._stop_reason,
                stop_detail=self._stop_detail,
            )

    # ----- writer thread -------------------------------------------------------------

    def _stop(self, reason: str, detail: str) -> None:
        if self._stopped.is_set():
            return
        with self._lock:
            self._stop_reason, self._stop_detail = reason, detail
        self._stopped.set()
        logger.warning("recording stopped (%s): %s; the flight goes on", reason, detail)
        try:
            self._sink.close()
        except Exception as exc:  # a failing disk must not take the writer down
            logger.warning("recorder: closing after stop failed: %s", exc)

    def _check_bounds(self, check_free: bool) -> None:
        used = self._sink.bytes_on_disk()
        if used >= self.config.max_bytes:
            self._stop(StopReason.MAX_BYTES, f"{used} bytes >= cap {self.config.max_bytes}")
            return
        if check_free:
            free = shutil.disk_usage(self.flight_dir).free
            if free < self.config.min_free_bytes:
                self._stop(
                    StopReason.MIN_FREE_SPACE,
                    f"{free} bytes free < minimum {self.config.min_free_bytes}",
                )

    def _run(self) -> None:
        cfg = self.config
        try:
            self._sink.open()
        except Exception as exc:
            self._stop(StopReason.WRITE_ERROR, f"cannot open the recording: {exc}")
        now = time.monotonic()
        next_flush = now + cfg.flush_interval_s
        next_fsync = now + cfg.fsync_interval_s
        next_check = now
        while True:
            timeout = max(0.0, min(next_flush, next_check) - time.monotonic())
            try:
                item = self._queue.get(timeout=timeout)
            except queue.Empty:
                item = None
            if item is _CLOSE:
                break
            if item is not None:
                self._handle(item)
            if self._stopped.is_set():
                continue
            now = time.monotonic()
            try:
                if now >= next_flush:
                    fsync = cfg.fsync_interval_s > 0 and now >= next_fsync
                    self._sink.flush(fsync)
                    next_flush = now + cfg.flush_interval_s
                    if fsync:
                        next_fsync = now + cfg.fsync_interval_s
                if now >= next_check:
                    self._check_bounds(check_free=True)
                    next_check = now + cfg.disk_check_interval_s
            except Exception as exc:
                self._stop(StopReason.WRITE_ERROR, str(exc))
        if not self._stopped.is_set():
            try:
                self._sink.close()
            except Exception as exc:
                self._stop(StopReason.WRITE_ERROR, f"closing: {exc}")

    def _handle(self, item: RecordItem) -> None:
        if item.kind == ItemKind.FRAME:
            self._frame_slots.release()
        if self._stopped.is_set():
            with self._lock:
                self._discarded += 1
            return
        try:
            self._sink.write(item)
            with self._lock:
                self._written[item.kind] += 1
            self._check_bounds(check_free=False)
        except Exception as exc:
            self._stop(StopReason.WRITE_ERROR, f"{item.kind}: {exc}")

    # ----- closing -------------------------------------------------------------------

    def close(self, timeout_s: float = 10.0) -> RecorderStats:
        """Flush everything, stop the writer thread and write ``recording.json``."""
        if self._closed:
            return self.stats()
        self._closed = True
        assert self._thread is not None
        deadline = time.monotonic() + timeout_s
        with contextlib.suppress(queue.Full):
            self._queue.put(_CLOSE, timeout=timeout_s)
        self._thread.join(max(0.0, deadline - time.monotonic()))
        if self._thread.is_alive():
            with self._lock:
                if self._stop_reason is None:
                    self._stop_reason = StopReason.CLOSE_TIMEOUT
                    self._stop_detail = f"writer still busy after {timeout_s} s"
            logger.warning("recorder: writer did not finish within %.1f s", timeout_s)
        try:
            self._write_manifest(complete=True)
        except OSError as exc:
            logger.warning("recorder: cannot write %s: %s", MANIFEST_JSON, exc)
        return self.stats()

    def _write_manifest(self, complete: bool) -> None:
        write_manifest(
            self.flight_dir / MANIFEST_JSON,
            config=self.config,
            flight=self.flight_dir.name,
            started_unix_s=self._started_unix_s,
            clock_offset_s=self.clock_offset_s,
            stats=self.stats(),
            complete=complete,
            bytes_on_disk=self._sink.bytes_on_disk() if complete else 0,
        )

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
