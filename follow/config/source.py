"""Frame source sections: the sim camera, an OpenCV capture, or an image folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field

from follow.config._base import Section

__all__ = ["FolderSourceConfig", "OpenCVSourceConfig", "SimSourceConfig", "SourceConfig"]


class SimSourceConfig(Section):
    """The sim camera, rendering the scenario from the vehicle's telemetry pose."""

    type: Literal["sim"] = Field(default="sim", description="Source kind: the sim camera.")
    fps: float | None = Field(
        default=None,
        gt=0.0,
        le=240.0,
        description="Render rate in frames/s; null: the scenario's fps.",
    )
    stall_timeout_s: float = Field(
        default=0.5, gt=0.0, le=10.0, description="No new frame for this long (s) means stalled."
    )


class OpenCVSourceConfig(Section):
    """An OpenCV capture: a device index, a video file, RTSP, or a UDP/RTP stream."""

    type: Literal["opencv"] = Field(default="opencv", description="Source kind: cv2.VideoCapture.")
    uri: int | str = Field(
        description="What to open: a device index (0), a file, 'rtsp://...', 'udp://...', "
        "or a GStreamer pipeline (backend gstreamer).",
    )
    backend: Literal["any", "ffmpeg", "gstreamer", "v4l2"] = Field(
        default="any", description="OpenCV capture backend."
    )
    width_px: int | None = Field(
        default=None, ge=16, le=8192, description="Requested capture width in pixels; null: as is."
    )
    height_px: int | None = Field(
        default=None, ge=16, le=8192, description="Requested capture height in pixels; null: as is."
    )
    fps: float | None = Field(
        default=None,
        gt=0.0,
        le=240.0,
        description="Requested capture rate in frames/s; null: as is.",
    )
    loop: bool = Field(default=False, description="Restart a video file at its end.")
    realtime: bool = Field(
        default=True,
        description="Pace a video file at its own frame rate (false: as fast as read).",
    )
    reopen_backoff_s: float = Field(
        default=1.0, gt=0.0, le=60.0, description="Wait (s) before reopening a failed capture."
    )
    stall_timeout_s: float = Field(
        default=1.0, gt=0.0, le=10.0, description="No new frame for this long (s) means stalled."
    )


class FolderSourceConfig(Section):
    """A folder of images played in name order."""

    type: Literal["folder"] = Field(default="folder", description="Source kind: an image folder.")
    path: Path = Field(description="The folder (relative: against the config file's folder).")
    pattern: str = Field(default="*.jpg", min_length=1, description="Glob of the image names.")
    fps: float = Field(default=30.0, gt=0.0, le=240.0, description="Playback rate in frames/s.")
    loop: bool = Field(default=False, description="Start again after the last image.")
    stall_timeout_s: float = Field(
        default=1.0, gt=0.0, le=10.0, description="No new frame for this long (s) means stalled."
    )


SourceConfig = Annotated[
    SimSourceConfig | OpenCVSourceConfig | FolderSourceConfig, Field(discriminator="type")
]
