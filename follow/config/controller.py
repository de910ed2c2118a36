"""The controller section: follow geometry, PID gains and output limits per axis."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from follow.config._base import Section

__all__ = ["ControllerConfig", "LinearAxisConfig", "PidGainsConfig", "YawAxisConfig"]


class PidGainsConfig(Section):
    """PID gains shared by every axis (the units are the same: output per error)."""

    kp_per_s: float = Field(default=0.5, ge=0.0, le=20.0, description="Proportional gain (1/s).")
    ki_per_s2: float = Field(default=0.0, ge=0.0, le=10.0, description="Integral gain (1/s^2).")
    kd: float = Field(
        default=0.0, ge=0.0, le=10.0, description="Derivative gain on the measurement (-)."
    )
    d_filter_tau_s: float = Field(
        default=0.1, ge=0.0, le=5.0, description="Low-pass time constant of the derivative (s)."
    )
    integral_limit_frac: float = Field(
        default=0.3,
        ge=0.0,
        le=1.0,
        description="Integral term bounded to this share of the output limit.",
    )
    integral_band: float | None = Field(
        default=None,
        gt=0.0,
        le=1000.0,
        description="The integral grows only while |error| is within this (the axis's "
        "unit: m or deg); null: always (integral separation against transient windup).",
    )


class LinearAxisConfig(PidGainsConfig):
    """A translation axis: gains, deadband and limits in metres."""

    deadband_m: float = Field(
        default=0.2, ge=0.0, le=10.0, description="Errors inside this are zero (m)."
    )
    max_speed_m_s: float = Field(default=4.0, gt=0.0, le=20.0, description="Output limit (m/s).")
    max_accel_m_s2: float = Field(default=2.0, gt=0.0, le=20.0, description="Slew limit (m/s^2).")


class YawAxisConfig(PidGainsConfig):
    """The yaw axis: gains, deadband and limits in degrees."""

    deadband_deg: float = Field(
        default=1.0, ge=0.0, le=30.0, description="Bearing errors inside this are zero (deg)."
    )
    max_rate_deg_s: float = Field(
        default=45.0, gt=0.0, le=360.0, description="Output limit (deg/s)."
    )
    max_accel_deg_s2: float = Field(
        default=90.0, gt=0.0, le=2000.0, description="Slew limit (deg/s^2)."
    )


# Each axis's embedded defaults, where they differ from its class's. A config that names
# some of an axis's fields keeps these for the rest (merged before validation), as a
# config that names none does.
_AXIS_DEFAULTS: dict[str, dict[str, Any]] = {
    "yaw": {"kp_per_s": 1.5, "kd": 0.05},
    "forward": {"kp_per_s": 0.6, "ki_per_s2": 0.15, "kd": 0.1, "integral_band": 1.0,
                "max_accel_m_s2": 3.0},
    "vertical": {"kp_per_s": 0.8, "max_speed_m_s": 1.5, "max_accel_m_s2": 1.5},
}  # fmt: skip


class ControllerConfig(Section):
    """PID visual servoing toward a follow distance and height behind the target."""

    @model_validator(mode="before")
    @classmethod
    def _axis_defaults(cls, data: Any) -> Any:
        """An axis given in part keeps its embedded defaults for the fields not given."""
        if not isinstance(data, dict):
            return data
        merged = dict(data)
        for name, defaults in _AXIS_DEFAULTS.items():
            given = merged.get(name)
            if isinstance(given, dict):
                merged[name] = {**defaults, **given}
        return merged

    follow_distance_m: float = Field(
        default=12.0,
        ge=1.0,
        le=100.0,
        description="Horizontal distance to keep from the target (m).",
    )
    follow_height_m: float = Field(
        default=8.0, ge=1.0, le=120.0, description="Height above home to hold (m)."
    )
    settle_s: float = Field(
        default=10.0,
        ge=0.0,
        le=600.0,
        description="The summary's steady-state figures count from this long after engage (s).",
    )
    vertical_mode: Literal["height", "centre"] = Field(
        default="height",
        description="'height': hold follow_height_m; 'centre': climb or sink to keep the target "
        "vertically centred in the image (follow_height_m is then unused).",
    )
    lateral_offset_deg: float | None = Field(
        default=None,
        ge=-180.0,
        le=180.0,
        description="Hold this angle around the moving target from straight behind it, "
        "positive to the target's right (deg); null: no lateral station keeping.",
    )
    lateral_gain_per_s: float = Field(
        default=0.3,
        ge=0.0,
        le=5.0,
        description="Gain from arc-length error to lateral speed (1/s).",
    )
    lateral_min_target_speed_m_s: float = Field(
        default=0.5,
        ge=0.0,
        le=10.0,
        description="The lateral offset acts only above this target speed.",
    )
    feedforward_gain: float = Field(
        default=1.0, ge=0.0, le=1.5, description="Share of the target's velocity fed forward (-)."
    )
    approach_speed_m_s: float | None = Field(
        default=None,
        gt=0.0,
        le=20.0,
        description="Planned approach: the range setpoint moves from the range at engage to "
        "follow_distance_m at most this fast (m/s), slowing within approach_accel_m_s2, and "
        "the loop tracks it; null: the setpoint is follow_distance_m from the start.",
    )
    approach_accel_m_s2: float = Field(
        default=0.5,
        gt=0.0,
        le=20.0,
        description="How fast the planned approach's closing speed may change (m/s^2).",
    )
    speed_compensation: bool = Field(
        default=True,
        description="Divide the horizontal command by the vehicle's measured speed ratio "
        "(achieved over commanded speed in steady flight, follow.estimation.speed_ratio), so "
        "that the vehicle flies the speed the loop asks for; the output limits still bound it.",
    )
    speed_ratio_initial: float = Field(
        default=1.0,
        ge=0.5,
        le=1.5,
        description="The vehicle's speed ratio assumed until 2 s of steady flight have "
        "measured it (-): 1.0 assumes nothing; 0.78 is what the sim vehicle and a PX4 SITL "
        "fly of a command.",
    )
    max_speed_compensation: float = Field(
        default=1.4,
        ge=1.0,
        le=2.0,
        description="The compensation scales the horizontal command by at most this factor "
        "(and by at least its inverse) (-).",
    )
    yaw: YawAxisConfig = Field(
        default_factory=lambda: YawAxisConfig(**_AXIS_DEFAULTS["yaw"]),
        description="Yaw rate from the bearing error.",
    )
    forward: LinearAxisConfig = Field(
        default_factory=lambda: LinearAxisConfig(**_AXIS_DEFAULTS["forward"]),
        description="Forward speed from the range error.",
    )
    vertical: LinearAxisConfig = Field(
        default_factory=lambda: LinearAxisConfig(**_AXIS_DEFAULTS["vertical"]),
        description="Vertical speed from the height error.",
    )
    right_max_speed_m_s: float = Field(
        default=4.0, gt=0.0, le=20.0, description="Lateral output limit (m/s)."
    )
    right_max_accel_m_s2: float = Field(
        default=2.0, gt=0.0, le=20.0, description="Lateral slew limit (m/s^2)."
    )
