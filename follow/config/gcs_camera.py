"""The gcs_camera section: the app as a MAVLink camera for a ground station's tracking."""

from __future__ import annotations

from pydantic import Field

from follow.config._base import Section

__all__ = ["GcsCameraConfig"]


class GcsCameraConfig(Section):
    """A MAVLink camera component on a ground-station link (QGroundControl's click-to-track)."""

    enabled: bool = Field(default=False, description="Serve the MAVLink camera protocol.")
    url: str = Field(
        default="udpout:127.0.0.1:14550",
        min_length=1,
        description="pymavlink connection string of the ground-station link (QGC listens "
        "on UDP 14550 by default).",
    )
    system_id: int = Field(
        default=1, ge=1, le=255, description="MAVLink system id: the vehicle's (autopilot's)."
    )
    component_id: int = Field(
        default=100, ge=1, le=255, description="MAVLink component id (100: MAV_COMP_ID_CAMERA)."
    )
    point_box_frac: float = Field(
        default=0.1,
        gt=0.0,
        le=1.0,
        description="A track-point command without a radius selects a square this share of "
        "the image width.",
    )
