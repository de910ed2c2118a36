"""Store camera frames crash-safely: short MP4 segments, or PNG files in chunk folders.

An MP4 file is readable only once closed (its index is written last), so frames go to
segments of ``segment_duration_s``; a killed process loses only the open segment. PNG
files are written to a temporary name and renamed, so every file present is complete.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

__all__ = ["FrameStore", "Mp4SegmentStore", "PngChunkStore", "RecordingError", "frame_path"]


class RecordingError(Exception):
    """The recorder could not write (the video writer did not open, or a write failed)."""


class FrameStore(Protocol):
    """Where frames go. ``write`` returns (segment number, position in the segment)."""

    def write(self, image_bgr: np.ndarray, frame_index: int, t_capture_s: float) -> tuple[int, int]:
        """Store one frame."""
        ...

    def bytes_on_disk(self) -> int:
        """Bytes used so far (including the open segment as far as flushed)."""
        ...

    def close(self) -> None:
        """Close the open segment so that it is readable."""
        ...


def _as_bgr(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(image)


def segment_name(segment: int) -> str:
    """File name of an MP4 segment."""
    return f"segment_{segment:05d}.mp4"


def frame_path(video_dir: Path, segment: int, frame_index: int) -> Path:
    """Path of one PNG frame."""
    return video_dir / f"chunk_{segment:05d}" / f"{frame_index:08d}.png"


class _Segmenter:
    def __init__(self, segment_duration_s: float) -> None:
        self.segment_duration_s = segment_duration_s
        self.segment = -1
        self.position = 0
        self.start_s = 0.0
        self.size: tuple[int, int] | None = None

    def needs_new(self, t_s: float, size: tuple[int, int]) -> bool:
        return (
            self.segment < 0
            or size != self.size
            or t_s - self.start_s >= self.segment_duration_s
            or t_s < self.start_s
        )

    def start(self, t_s: float, size: tuple[int, int]) -> None:
        self.segment += 1
        self.position = 0
        self.start_s = t_s
        self.size = size


class Mp4SegmentStore:
    """MP4 segments through ``cv2.VideoWriter`` (``segment_NNNNN.mp4``)."""

    def __init__(self, video_dir: Path, segment_duration_s: float, fps: float, fourcc: str) -> None:
        self.video_dir = video_dir
        self.video_dir.mkdir(parents=True, exist_ok=True)
        self._seg = _Segmenter(segment_duration_s)
        self._fps = fps
        self._fourcc = cv2.VideoWriter.fourcc(*fourcc)
        self._writer: cv2.VideoWriter | None = None
        self._current: Path | None = None
        self._closed_bytes = 0

    def _close_segment(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if self._current is not None and self._current.exists():
            self._closed_bytes += self._current.stat().st_size
        self._current = None

    def write(self, image_bgr: np.ndarray, frame_index: int, t_capture_s: float) -> tuple[int, int]:
        """Append a frame, starting a new segment when due or when the size changes."""
        image = _as_bgr(image_bgr)
        size = (int(image.shape[1]), int(image.shape[0]))
        if self._seg.needs_new(t_capture_s, size):
            self._close_segment()
            self._seg.start(t_capture_s, size)
            path = self.video_dir / segment_name(self._seg.segment)
            writer = cv2.VideoWriter(str(path), self._fourcc, self._fps, size)
            if not writer.isOpened():
                raise RecordingError(f"cannot open video writer for {path}")
            self._writer, self._current = writer, path
        assert self._writer is not None
        self._writer.write(image)
        position = self._seg.position
        self._seg.position += 1
        return self._seg.segment, position

    def bytes_on_disk(self) -> int:
        """Closed segments plus what the open segment has flushed."""
        current = 0
        if self._current is not None:
            try:
                current = self._current.stat().st_size
            except FileNotFoundError:
                current = 0
        return self._closed_bytes + current

    def close(self) -> None:
        """Close the open segment."""
        self._close_segment()


class PngChunkStore:
    """Lossless PNG frames in ``chunk_NNNNN/`` folders, one folder per segment duration."""

    def __init__(self, video_dir: Path, segment_duration_s: float) -> None:
        self.video_dir = video_dir
        self.video_dir.mkdir(parents=True, exist_ok=True)
        self._seg = _Segmenter(segment_duration_s)
        self._bytes = 0

    def write(self, image_bgr: np.ndarray, frame_index: int, t_capture_s: float) -> tuple[int, int]:
        """Encode and store one frame atomically (temporary name, then rename)."""
        image = _as_bgr(image_bgr)
        size = (int(image.shape[1]), int(image.shape[0]))
        if self._seg.needs_new(t_capture_s, size):
            self._seg.start(t_capture_s, size)
        ok, encoded = cv2.imencode(".png", image)
        if not ok:
            raise RecordingError(f"cannot encode frame {frame_index} as PNG")
        path = frame_path(self.video_dir, self._seg.segment, frame_index)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".png.part")
        tmp.write_bytes(encoded.tobytes())
        os.replace(tmp, path)
        self._bytes += int(encoded.size)
        position = self._seg.position
        self._seg.position += 1
        return self._seg.segment, position

    def bytes_on_disk(self) -> int:
        """Bytes of PNG data written."""
        return self._bytes

    def close(self) -> None:
        """Nothing stays open between frames."""
