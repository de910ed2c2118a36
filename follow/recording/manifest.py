"""``recording.json``: what a recording holds and how it ended; the recorder's counts."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from follow.recording.config import RecorderConfig
from follow.recording.folder import (
    CONFIG_YAML,
    EVENTS_JSONL,
    FLIGHT_TLOG,
    FRAMES_CSV,
    RESULTS_JSONL,
    VIDEO_DIR,
    WEIGHTS_JSON,
)

__all__ = ["MANIFEST_JSON", "RECORDING_FORMAT", "RecorderStats", "StopReason", "write_manifest"]

MANIFEST_JSON = "recording.json"
RECORDING_FORMAT = "siamfollow-recording"


class StopReason:
    """Why recording stopped before ``close()`` (``recording.json`` ``stop_reason``)."""

    MAX_BYTES = "max_bytes"
    MIN_FREE_SPACE = "min_free_space"
    WRITE_ERROR = "write_error"
    CLOSE_TIMEOUT = "close_timeout"


@dataclass(frozen=True)
class RecorderStats:
    """Counts by item kind, drops, and why recording stopped (None while it runs)."""

    queued: Mapping[str, int] = field(default_factory=dict)
    written: Mapping[str, int] = field(default_factory=dict)
    dropped: Mapping[str, int] = field(default_factory=dict)
    discarded_after_stop: int = 0
    stop_reason: str | None = None
    stop_detail: str | None = None

    @property
    def dropped_total(self) -> int:
        """All items dropped because the queue was full."""
        return int(sum(self.dropped.values()))


def write_manifest(
    path: Path,
    *,
    config: RecorderConfig,
    flight: str,
    started_unix_s: float,
    clock_offset_s: float,
    stats: RecorderStats,
    complete: bool,
    bytes_on_disk: int,
) -> None:
    """Write the manifest atomically (temporary file, then rename)."""
    manifest = {
        "format": RECORDING_FORMAT,
        "version": 1,
        "complete": complete,
        "flight": flight,
        "started_unix_s": started_unix_s,
        "closed_unix_s": time.time() if complete else None,
        "clock_offset_s": clock_offset_s,
        "video": {
            "format": config.video_format.value,
            "dir": VIDEO_DIR,
            "segment_duration_s": config.segment_duration_s,
            "fps": config.video_fps,
            "fourcc": config.mp4_fourcc,
        },
        "files": {
            "frames": FRAMES_CSV,
            "results": RESULTS_JSONL,
            "events": EVENTS_JSONL,
            "tlog": FLIGHT_TLOG,
            "config": CONFIG_YAML,
            "weights": WEIGHTS_JSON,
        },
        "bounds": {"max_bytes": config.max_bytes, "min_free_bytes": config.min_free_bytes},
        "bytes_on_disk": bytes_on_disk,
        "queued": dict(stats.queued),
        "written": dict(stats.written),
        "dropped": dict(stats.dropped),
        "dropped_total": stats.dropped_total,
        "discarded_after_stop": stats.discarded_after_stop,
        "stop_reason": stats.stop_reason,
        "stop_detail": stats.stop_detail,
    }
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
