"""Settings of the flight recorder."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = ["RecorderConfig", "VideoFormat"]


class VideoFormat(str, Enum):
    """How camera frames are stored."""

    MP4 = "mp4"  # short MP4 segments through cv2.VideoWriter (lossy, compact)
    PNG = "png"  # one PNG per frame in chunk folders (lossless, large)


@dataclass(frozen=True)
class RecorderConfig:
    """Recorder settings. Bytes are bytes, times are seconds.

    The queue holds at most ``queue_size`` items, of which at most ``max_queued_frames``
    frames; beyond that items are dropped and counted. Recording stops (the caller goes
    on) when the flight folder reaches ``max_bytes`` or the disk's free space falls
    below ``min_free_bytes``.
    """

    enabled: bool = True
    video_format: VideoFormat = VideoFormat.MP4
    segment_duration_s: float = 1.0
    video_fps: float = 30.0
    mp4_fourcc: str = "mp4v"
    queue_size: int = 512
    max_queued_frames: int = 16
    max_bytes: int = 8 * 1024**3
    min_free_bytes: int = 512 * 1024**2
    disk_check_interval_s: float = 1.0
    flush_interval_s: float = 0.25
    fsync_interval_s: float = 1.0
    drop_warning_interval_s: float = 5.0
    heartbeat_interval_s: float = 1.0
    vehicle_system_id: int = 1
    vehicle_component_id: int = 1
    companion_system_id: int = 1
    companion_component_id: int = 191
    origin_lat_deg: float | None = None
    origin_lon_deg: float | None = None
    origin_alt_msl_m: float = 0.0

    def __post_init__(self) -> None:
        positive = ("segment_duration_s", "video_fps", "disk_check_interval_s", "flush_interval_s")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"recorder.{name} must be > 0, got {getattr(self, name)!r}")
        if self.queue_size < 1 or self.max_queued_frames < 1:
            raise ValueError("recorder.queue_size and recorder.max_queued_frames must be >= 1")
        if self.max_bytes < 1 or self.min_free_bytes < 0 or self.fsync_interval_s < 0:
            raise ValueError(
                "recorder.max_bytes must be >= 1, min_free_bytes and fsync_interval_s >= 0"
            )
        if len(self.mp4_fourcc) != 4:
            raise ValueError(f"recorder.mp4_fourcc must be 4 characters, got {self.mp4_fourcc!r}")
        for name in ("vehicle_system_id", "companion_system_id"):
            if not 1 <= getattr(self, name) <= 255:
                raise ValueError(f"recorder.{name} must be in 1..255")
        if (self.origin_lat_deg is None) != (self.origin_lon_deg is None):
            raise ValueError("recorder.origin_lat_deg and origin_lon_deg go together")
