"""The gimbal section: whether the app points a MAVLink gimbal, its loop and its limits."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from follow.config._base import Section

__all__ = ["GimbalAxisConfig", "GimbalConfig"]


class GimbalAxisConfig(Section):
    """One gimbal axis: a rate loop on the angle error (deg in, deg/s out)."""

    kp_per_s: float = Field(
        default=3.0, ge=0.0, le=30.0, description="Rate per degree of error (1/s)."
    )
    ki_per_s2: float = Field(default=0.0, ge=0.0, le=20.0, description="Integral gain (1/s^2).")
    deadband_deg: float = Field(
        default=1.0,
        ge=0.0,
        le=10.0,
        description="Errors inside this are zero (deg): the gimbal does not chase the box's "
        "jitter, which the range estimate would feel.",
    )
    max_rate_deg_s: float = Field(
        default=60.0, gt=0.0, le=360.0, description="Rate command limit (deg/s)."
    )
    max_accel_deg_s2: float = Field(
        default=400.0, gt=0.0, le=5000.0, description="Slew limit of the rate command (deg/s^2)."
    )


class GimbalConfig(Section):
    """A stabilised pitch-yaw gimbal pointed over MAVLink Gimbal Protocol v2 (docs/gimbal.md).

    Angles follow the protocol: pitch from the horizon, up positive (a camera looking down
    has a negative pitch); yaw from the vehicle's heading, right positive.
    """

    enabled: bool = Field(
        default=False,
        description="Point the vehicle's gimbal while following (through MAVSDK's Gimbal "
        "plugin); false: the camera is fixed at camera.pitch_down_deg.",
    )
    mode: Literal["pitch", "pitch_yaw"] = Field(
        default="pitch",
        description="'pitch': the gimbal centres the target vertically, its yaw is brought "
        "to zero and the vehicle yaws as without a gimbal; 'pitch_yaw': the gimbal also yaws "
        "toward the target within its limits while the vehicle's yaw loop turns the vehicle "
        "after it, bringing the gimbal's yaw back to zero.",
    )
    gimbal_id: int | None = Field(
        default=None,
        ge=1,
        le=255,
        description="Which gimbal, as MAVSDK numbers the gimbals it finds (from 1); null: "
        "the only one the vehicle has (with more than one, engaging is refused).",
    )
    pitch: GimbalAxisConfig = Field(
        default_factory=GimbalAxisConfig, description="Pitch rate from the vertical error."
    )
    yaw: GimbalAxisConfig = Field(
        default_factory=GimbalAxisConfig,
        description="Yaw rate from the horizontal error (pitch_yaw) or the yaw offset (pitch).",
    )
    min_pitch_deg: float = Field(
        default=-90.0, ge=-120.0, le=0.0, description="Lowest pitch commanded (deg, down -)."
    )
    max_pitch_deg: float = Field(
        default=10.0, ge=-90.0, le=45.0, description="Highest pitch commanded (deg)."
    )
    max_yaw_deg: float = Field(
        default=60.0,
        ge=0.0,
        le=180.0,
        description="Largest yaw offset from the heading commanded, either way (deg).",
    )
    yaw_feedforward: bool = Field(
        default=True,
        description="pitch_yaw: turn the gimbal against the vehicle's commanded yaw rate, so "
        "the vehicle's turn does not move the camera off the target.",
    )
    attitude_timeout_s: float = Field(
        default=0.5,
        gt=0.0,
        le=10.0,
        description="No gimbal attitude for longer than this while the app points it: a "
        "fault, zero command and HOLD (s).",
    )
    max_attitude_error_deg: float = Field(
        default=15.0,
        gt=0.0,
        le=90.0,
        description="The gimbal's attitude this far from where the commanded rates should "
        "have put it ...",
    )
    attitude_error_timeout_s: float = Field(
        default=1.0,
        gt=0.0,
        le=10.0,
        description="... for longer than this: a fault, zero command and HOLD (s).",
    )
    control_confirm_s: float = Field(
        default=2.0,
        gt=0.0,
        le=10.0,
        description="The gimbal manager must report the app in control this soon after it "
        "took control, else a fault (s).",
    )

    @model_validator(mode="after")
    def _limits(self) -> GimbalConfig:
        if self.min_pitch_deg >= self.max_pitch_deg:
            raise ValueError("min_pitch_deg must be below max_pitch_deg")
        return self
