"""The primitives every stage shares: value types, the camera model, time, data files.

Nothing here does I/O or knows the pipeline. This package's own namespace is the one
public face of ``follow`` for ``sim`` (the import contract in ``pyproject.toml``): the
pose and camera model the renderer projects with, the flight modes the sim autopilot
reports, and where the data files are.
"""

from follow.core.data_files import data_root
from follow.core.geometry import CameraIntrinsics, CameraModel, CameraMount, Pose
from follow.core.types import FlightMode

__all__ = ["CameraIntrinsics", "CameraModel", "CameraMount", "FlightMode", "Pose", "data_root"]
