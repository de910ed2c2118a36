"""Maps the app config's ``recorder`` section onto ``follow.recording.RecorderConfig``."""

from __future__ import annotations

from follow.config import AppConfig
from follow.recording import RecorderConfig, VideoFormat

__all__ = ["recorder_config_from_app"]


def recorder_config_from_app(config: AppConfig) -> RecorderConfig:
    """The recorder's own config for an app config."""
    rec = config.recorder
    fps = getattr(config.source, "fps", None) or 30.0
    return RecorderConfig(
        enabled=rec.enabled,
        video_format=VideoFormat.PNG if rec.lossless else VideoFormat.MP4,
        segment_duration_s=rec.segment_s,
        video_fps=float(fps),
        queue_size=rec.queue_size,
        max_bytes=int(rec.max_total_mb * 1024 * 1024),
        min_free_bytes=int(rec.min_free_mb * 1024 * 1024),
    )
