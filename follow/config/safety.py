"""The safety section: the flight envelope, timeouts and the engage gate."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from follow.config._base import Section
from follow.core.types import FlightMode

__all__ = ["SafetyConfig"]


class SafetyConfig(Section):
    """The envelope every command is clipped to, and when to stop (see docs/control.md)."""

    max_horizontal_speed_m_s: float = Field(
        default=5.0, gt=0.0, le=20.0, description="Horizontal speed limit (m/s)."
    )
    max_vertical_speed_m_s: float = Field(
        default=1.5, gt=0.0, le=5.0, description="Vertical speed limit, up or down (m/s)."
    )
    max_yaw_rate_deg_s: float = Field(
        default=60.0, gt=0.0, le=360.0, description="Yaw rate limit (deg/s)."
    )
    max_horizontal_accel_m_s2: float = Field(
        default=3.0, gt=0.0, le=20.0, description="Change of horizontal command limit (m/s^2)."
    )
    max_vertical_accel_m_s2: float = Field(
        default=2.0, gt=0.0, le=20.0, description="Change of vertical command limit (m/s^2)."
    )
    max_yaw_accel_deg_s2: float = Field(
        default=180.0, gt=0.0, le=2000.0, description="Change of yaw rate command limit (deg/s^2)."
    )
    min_height_m: float = Field(
        default=3.0, ge=0.5, le=500.0, description="Lowest height above home (m)."
    )
    max_height_m: float = Field(
        default=60.0, ge=1.0, le=500.0, description="Highest height above home (m)."
    )
    height_breach_margin_m: float = Field(
        default=1.5,
        ge=0.0,
        le=50.0,
        description="Outside the height band by more than this: HOLD (m).",
    )
    brake_time_s: float = Field(
        default=2.0,
        gt=0.0,
        le=20.0,
        description="Speed toward a height limit or the geofence is bounded by the distance "
        "left divided by this (s).",
    )
    geofence_radius_m: float = Field(
        default=100.0, gt=1.0, le=10000.0, description="Horizontal distance from home allowed (m)."
    )
    max_target_distance_m: float = Field(
        default=40.0,
        gt=1.0,
        le=1000.0,
        description="Estimated range beyond this: HOLD; no engage (m).",
    )
    confirm_frames: int = Field(
        default=5,
        ge=1,
        le=300,
        description="Consecutive confident frames before engage is allowed.",
    )
    confirm_min_score: float = Field(
        default=0.5, ge=0.0, le=1.0, description="Score counting as confident for confirm_frames."
    )
    lost_hold_s: float = Field(
        default=3.0, gt=0.0, le=120.0, description="LOST for this long: HOLD (s)."
    )
    regain_miss_m: float = Field(
        default=3.0,
        gt=0.0,
        le=1000.0,
        description="A target regained in LOST must lie within this of where the lost one "
        "was heading (its position moved on at its velocity, from regain_lookback_s before "
        "its last estimate), plus the two terms below; farther, it is something else and "
        "the app stays LOST (m).",
    )
    regain_miss_range_frac: float = Field(
        default=0.15,
        ge=0.0,
        le=2.0,
        description="The regain radius is at least this share of the range at the loss "
        "(the estimate's own noise grows with range).",
    )
    regain_miss_growth_m_s: float = Field(
        default=3.0,
        ge=0.0,
        le=100.0,
        description="The regain radius grows by this per second since the reference "
        "estimate: how much the target may have changed its velocity (m/s).",
    )
    regain_lookback_s: float = Field(
        default=0.5,
        ge=0.0,
        le=5.0,
        description="The prediction starts from the estimate this long before the last one "
        "of the loss: a tracker's last boxes before it loses a target (occluded, drifting) "
        "are its worst (s).",
    )
    regain_observe_s: float = Field(
        default=0.7,
        ge=0.0,
        le=5.0,
        description="A target regained in LOST is watched this long (no motion) before it "
        "is followed, and its velocity over that time must match the lost one's; 0: "
        "position only (s).",
    )
    regain_velocity_miss_m_s: float = Field(
        default=1.5,
        gt=0.0,
        le=100.0,
        description="The regained target's velocity may differ from the lost one's by this "
        "much, or by regain_velocity_miss_frac of its speed if that is more (m/s).",
    )
    regain_velocity_miss_frac: float = Field(
        default=0.5,
        ge=0.0,
        le=5.0,
        description="The velocity difference allowed at a regain as a share of the lost "
        "target's speed (a fast target turns by more m/s).",
    )
    regain_search: bool = Field(
        default=True,
        description="While LOST, send a tracker that holds nothing, or holds what the regain "
        "refused, to search where the lost target is heading (its predicted position "
        "projected into the frame); the regain checks still judge what it finds.",
    )
    lost_action: Literal["none", "land", "rtl"] = Field(
        default="none",
        description="After lost_abort_s without the target: land, return, or stay held.",
    )
    lost_abort_s: float = Field(
        default=20.0, gt=0.0, le=600.0, description="Time since the loss before lost_action (s)."
    )
    camera_stall_s: float = Field(
        default=0.5, gt=0.0, le=10.0, description="No frame for this long: zero velocity (s)."
    )
    camera_stall_hold_s: float = Field(
        default=2.0, gt=0.0, le=60.0, description="No frame for this long: HOLD (s)."
    )
    telemetry_timeout_s: float = Field(
        default=0.5,
        gt=0.0,
        le=30.0,
        description="No position or attitude for this long: the link is lost, HOLD (s). "
        "Telemetry comes at flight.telemetry_hz, so 0.5 s is many missed samples.",
    )
    watchdog_deadline_s: float = Field(
        default=0.3,
        gt=0.0,
        le=5.0,
        description="The dead-man watchdog stops the vehicle when the control loop misses "
        "its deadline by more than this (s).",
    )
    estimate_timeout_s: float = Field(
        default=0.6,
        gt=0.0,
        le=10.0,
        description="No valid target estimate for this long while following: LOST (s).",
    )
    offboard_confirm_s: float = Field(
        default=3.0,
        gt=0.0,
        le=30.0,
        description="The vehicle must report OFFBOARD within this after engage, else HOLD (s).",
    )
    min_battery_pct: float = Field(
        default=20.0,
        ge=0.0,
        le=100.0,
        description="Below this: no engage, and HOLD while following (%).",
    )
    engage_modes: tuple[FlightMode, ...] = Field(
        default=(FlightMode.HOLD, FlightMode.POSCTL, FlightMode.OFFBOARD, FlightMode.LOITER),
        min_length=1,
        description="Autopilot modes from which engage is allowed (ArduCopter: GUIDED reads "
        "as OFFBOARD, BRAKE as HOLD; LOITER is its pilot's hold).",
    )

    @model_validator(mode="after")
    def _ordered(self) -> SafetyConfig:
        if self.max_height_m <= self.min_height_m:
            raise ValueError("max_height_m: must be above min_height_m")
        if self.lost_abort_s < self.lost_hold_s:
            raise ValueError("lost_abort_s: must not be shorter than lost_hold_s")
        if self.camera_stall_hold_s < self.camera_stall_s:
            raise ValueError("camera_stall_hold_s: must not be shorter than camera_stall_s")
        if self.regain_observe_s >= self.lost_hold_s:
            raise ValueError(
                "regain_observe_s: must be shorter than lost_hold_s (a lost target would "
                "be held before it could be regained)"
            )
        return self
