"""The recorder section: what a flight folder holds and the caps on it."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from follow.config._base import Section

__all__ = ["RecorderConfig"]


class RecorderConfig(Section):
    """Recording of frames, results, commands, telemetry and events."""

    enabled: bool = Field(default=False, description="Record flights.")
    out_dir: Path = Field(
        default=Path("runs"), description="One folder per flight is made under this."
    )
    video: bool = Field(default=True, description="Record the camera frames as video.")
    queue_size: int = Field(
        default=512,
        ge=1,
        le=10_000,
        description="Items waiting for the writer; more are dropped, counted.",
    )
    segment_s: float = Field(
        default=1.0,
        ge=0.2,
        le=3600.0,
        description="Start a new video segment after this (s); a killed process loses at "
        "most the open segment.",
    )
    lossless: bool = Field(
        default=False, description="Store frames as PNG image chunks instead of MP4 segments."
    )
    max_total_mb: float = Field(
        default=2000.0, gt=0.0, le=1_000_000.0, description="Stop recording past this size (MB)."
    )
    min_free_mb: float = Field(
        default=500.0,
        ge=0.0,
        le=1_000_000.0,
        description="Stop recording below this free disk (MB).",
    )
