"""Frame sources: OpenCV capture, image folders and the sim camera, behind ``FrameSource``."""

from __future__ import annotations

from typing import Any

from follow.config import FolderSourceConfig, OpenCVSourceConfig, SimSourceConfig
from follow.sources.base import FrameSource, LatestFrameSlot, SourceError, SourceOpenError
from follow.sources.folder_source import FolderSource
from follow.sources.opencv_source import OpenCVSource, is_file_uri
from follow.sources.sim_camera_source import (
    PoseProvider,
    Renderer,
    SimCameraSource,
    pose_from_telemetry,
)

__all__ = [
    "FolderSource",
    "FrameSource",
    "LatestFrameSlot",
    "OpenCVSource",
    "PoseProvider",
    "Renderer",
    "SimCameraSource",
    "SourceError",
    "SourceOpenError",
    "is_file_uri",
    "make_source",
    "pose_from_telemetry",
]


def make_source(
    config: SimSourceConfig | OpenCVSourceConfig | FolderSourceConfig,
    *,
    scenario: Any = None,
    pose_provider: PoseProvider | None = None,
) -> FrameSource:
    """The source a ``source`` config section describes (not started yet).

    The sim camera needs the ``scenario`` and a ``pose_provider``.
    """
    if isinstance(config, OpenCVSourceConfig):
        return OpenCVSource(config)
    if isinstance(config, FolderSourceConfig):
        return FolderSource(config)
    if scenario is None or pose_provider is None:
        raise SourceError("the sim camera source needs a scenario and a pose provider")
    return SimCameraSource(scenario, pose_provider, config)
