"""The camera section: intrinsics and mount, building the one ``CameraModel``."""

from __future__ import annotations

from pydantic import Field

from follow.config._base import Section
from follow.core.geometry import CameraIntrinsics, CameraModel, CameraMount

__all__ = ["CameraConfig"]


class CameraConfig(Section):
    """Pinhole intrinsics and the body-to-camera mount."""

    from_scenario: bool = Field(
        default=False,
        description="Take intrinsics and mount from the sim scenario instead (sim source only).",
    )
    width_px: int = Field(default=640, ge=16, le=8192, description="Image width in pixels.")
    height_px: int = Field(default=480, ge=16, le=8192, description="Image height in pixels.")
    hfov_deg: float = Field(
        default=80.0, ge=1.0, le=170.0, description="Horizontal field of view (deg)."
    )
    pitch_down_deg: float = Field(
        default=30.0,
        ge=-30.0,
        le=90.0,
        description="Mount or gimbal pitch below the horizon (deg).",
    )
    yaw_deg: float = Field(
        default=0.0, ge=-180.0, le=180.0, description="Mount yaw, right positive (deg)."
    )
    roll_deg: float = Field(default=0.0, ge=-180.0, le=180.0, description="Mount roll (deg).")
    offset_forward_m: float = Field(
        default=0.0, ge=-2.0, le=2.0, description="Lever arm of the camera, body forward (m)."
    )
    offset_right_m: float = Field(
        default=0.0, ge=-2.0, le=2.0, description="Lever arm of the camera, body right (m)."
    )
    offset_down_m: float = Field(
        default=0.0, ge=-2.0, le=2.0, description="Lever arm of the camera, body down (m)."
    )
    stabilised: bool = Field(
        default=True,
        description="A gimbal keeps the camera level (ignores vehicle roll and pitch).",
    )

    def model(self) -> CameraModel:
        """The ``follow.core.geometry.CameraModel`` this section describes."""
        return CameraModel(
            intrinsics=CameraIntrinsics(
                width_px=self.width_px, height_px=self.height_px, hfov_deg=self.hfov_deg
            ),
            mount=CameraMount(
                pitch_down_deg=self.pitch_down_deg,
                yaw_deg=self.yaw_deg,
                roll_deg=self.roll_deg,
                offset_body_m=(self.offset_forward_m, self.offset_right_m, self.offset_down_m),
                stabilised=self.stabilised,
            ),
        )
