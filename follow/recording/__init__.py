"""Flight recording: one folder per flight, written by a thread that never blocks the caller.

See docs/recording.md for the folder layout, the file formats and the bounds.
"""

from __future__ import annotations

from follow.recording.config import RecorderConfig, VideoFormat
from follow.recording.items import ItemKind, RecordingSink, RecordItem
from follow.recording.manifest import RecorderStats, StopReason
from follow.recording.reader import (
    FrameIndexEntry,
    RecordedFrame,
    Recording,
    RecordingReadError,
    read_recording,
)
from follow.recording.recorder import Recorder
from follow.recording.tlog_writer import TlogWriter
from follow.recording.video import RecordingError

__all__ = [
    "FrameIndexEntry",
    "ItemKind",
    "RecordItem",
    "RecordedFrame",
    "Recorder",
    "RecorderConfig",
    "RecorderStats",
    "Recording",
    "RecordingError",
    "RecordingReadError",
    "RecordingSink",
    "StopReason",
    "TlogWriter",
    "VideoFormat",
    "read_recording",
]
