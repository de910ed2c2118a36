"""Load a recording folder back: frames with timestamps, results, events, the tlog.

Reads what a killed recorder left: a missing ``recording.json`` close, an unreadable
last MP4 segment and a partly written last line are all tolerated and counted.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from follow.logs import FlightLog, read_tlog
from follow.recording.folder import (
    EVENTS_JSONL,
    FLIGHT_TLOG,
    FRAMES_CSV,
    RESULTS_JSONL,
    VIDEO_DIR,
)
from follow.recording.manifest import MANIFEST_JSON, RECORDING_FORMAT
from follow.recording.video import frame_path, segment_name

__all__ = ["FrameIndexEntry", "RecordedFrame", "Recording", "RecordingReadError", "read_recording"]


class RecordingReadError(Exception):
    """The folder is not a recording (no manifest and no frame index)."""


@dataclass(frozen=True)
class FrameIndexEntry:
    """One row of ``frames.csv``."""

    frame_index: int
    t_capture_s: float
    t_receive_s: float
    t_capture_unix_s: float
    segment: int
    position: int


@dataclass(frozen=True, eq=False)
class RecordedFrame:
    """A frame read back from the video with its recorded timestamps."""

    frame_index: int
    t_capture_s: float
    t_receive_s: float
    image_bgr: np.ndarray


def _mp4_has_index(path: Path) -> bool:
    """True when an MP4 file has its ``moov`` box (written when the segment is closed)."""
    try:
        with open(path, "rb") as f:
            while header := f.read(8):
                if len(header) < 8:
                    return False
                size, box = int.from_bytes(header[:4], "big"), header[4:]
                if box == b"moov":
                    return True
                if size == 1:
                    large = f.read(8)
                    if len(large) < 8:
                        return False
                    size = int.from_bytes(large, "big") - 8
                elif size == 0:
                    return False
                if size < 8:
                    return False
                f.seek(size - 8, 1)
    except OSError:
        return False
    return False


def _read_jsonl(path: Path) -> tuple[tuple[dict[str, Any], ...], int]:
    rows: list[dict[str, Any]] = []
    damaged = 0
    if not path.exists():
        return (), 0
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if not line.strip():
                continue
            try:
                value = json.loads(line)
            except json.JSONDecodeError:
                damaged += 1
                continue
            if isinstance(value, dict):
                rows.append(value)
            else:
                damaged += 1
    return tuple(rows), damaged


def _read_index(path: Path) -> tuple[tuple[FrameIndexEntry, ...], int]:
    entries: list[FrameIndexEntry] = []
    damaged = 0
    if not path.exists():
        return (), 0
    with open(path, encoding="utf-8", newline="") as f:
        for row in csv.DictReader(f):
            try:
                entries.append(
                    FrameIndexEntry(
                        frame_index=int(row["frame_index"]),
                        t_capture_s=float(row["t_capture_s"]),
                        t_receive_s=float(row["t_receive_s"]),
                        t_capture_unix_s=float(row["t_capture_unix_s"]),
                        segment=int(row["segment"]),
                        position=int(row["position"]),
                    )
                )
            except (KeyError, TypeError, ValueError):
                damaged += 1
    return tuple(entries), damaged


@dataclass(frozen=True, eq=False)
class Recording:
    """A recording folder loaded for replay.

    ``frame_index`` lists every frame the recorder wrote; ``frames()`` yields those that
    can still be decoded (after a kill, the open segment is lost). Monotonic times
    convert to the tlog's Unix times by adding ``clock_offset_s``.
    """

    path: Path
    manifest: Mapping[str, Any]
    frame_index: tuple[FrameIndexEntry, ...]
    results: tuple[dict[str, Any], ...]
    events: tuple[dict[str, Any], ...]
    tlog: FlightLog | None
    damaged_lines: int

    @property
    def complete(self) -> bool:
        """True when the recorder closed cleanly."""
        return bool(self.manifest.get("complete", False))

    @property
    def clock_offset_s(self) -> float:
        """Unix time minus the recorder's monotonic clock."""
        return float(self.manifest.get("clock_offset_s", 0.0))

    @property
    def video_format(self) -> str:
        """``"mp4"`` or ``"png"``."""
        video = self.manifest.get("video", {})
        return str(video.get("format", "mp4")) if isinstance(video, Mapping) else "mp4"

    def frames(self) -> Iterator[RecordedFrame]:
        """Decode the recorded frames in order, skipping any that cannot be read."""
        video_dir = self.path / VIDEO_DIR
        if self.video_format == "png":
            for entry in self.frame_index:
                image = cv2.imread(str(frame_path(video_dir, entry.segment, entry.frame_index)))
                if image is not None:
                    yield RecordedFrame(
                        entry.frame_index, entry.t_capture_s, entry.t_receive_s, image
                    )
            return
        by_segment: dict[int, list[FrameIndexEntry]] = {}
        for entry in self.frame_index:
            by_segment.setdefault(entry.segment, []).append(entry)
        for segment in sorted(by_segment):
            yield from self._segment_frames(video_dir / segment_name(segment), by_segment[segment])

    @staticmethod
    def _segment_frames(path: Path, entries: list[FrameIndexEntry]) -> Iterator[RecordedFrame]:
        if not _mp4_has_index(path):
            return  # the segment that was open when the recorder died
        capture = cv2.VideoCapture(str(path))
        try:
            if not capture.isOpened():
                return
            wanted = {e.position: e for e in entries}
            position = 0
            last = max(wanted)
            while position <= last:
                ok, image = capture.read()
                if not ok:
                    return
                entry = wanted.get(position)
                if entry is not None:
                    yield RecordedFrame(
                        entry.frame_index, entry.t_capture_s, entry.t_receive_s, image
                    )
                position += 1
        finally:
            capture.release()


def read_recording(path: str | Path) -> Recording:
    """Load a recording folder (complete or left behind by a killed process)."""
    path = Path(path)
    manifest: dict[str, Any] = {}
    manifest_path = path / MANIFEST_JSON
    if manifest_path.exists():
        try:
            loaded = json.loads(manifest_path.read_text(encoding="utf-8"))
            if isinstance(loaded, dict):
                manifest = loaded
        except json.JSONDecodeError:
            manifest = {}
    if not manifest and not (path / FRAMES_CSV).exists():
        raise RecordingReadError(f"{path}: not a recording (no {MANIFEST_JSON} or {FRAMES_CSV})")
    if manifest and manifest.get("format") != RECORDING_FORMAT:
        raise RecordingReadError(f"{path}: {MANIFEST_JSON} is not a {RECORDING_FORMAT} manifest")
    index, bad_index = _read_index(path / FRAMES_CSV)
    results, bad_results = _read_jsonl(path / RESULTS_JSONL)
    events, bad_events = _read_jsonl(path / EVENTS_JSONL)
    tlog_path = path / FLIGHT_TLOG
    tlog = read_tlog(tlog_path) if tlog_path.exists() else None
    return Recording(
        path=path,
        manifest=manifest,
        frame_index=index,
        results=results,
        events=events,
        tlog=tlog,
        damaged_lines=bad_index + bad_results + bad_events,
    )
