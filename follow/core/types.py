"""Value objects passed between the stages of the follow pipeline.

All are frozen dataclasses with units in their field names. Body frame is FRD
(forward, right, down); world frame is local NED with the origin at home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

__all__ = [
    "GIMBAL_APP_CONTROLS",
    "FlightMode",
    "FollowState",
    "Frame",
    "GimbalCommand",
    "TargetEstimate",
    "Telemetry",
    "TrackUpdate",
    "VelocityCommand",
]


GIMBAL_APP_CONTROLS = "app"
"""``Telemetry.gimbal_controller`` when the gimbal manager reports this app in control."""


class FollowState(str, Enum):
    """States of the follow state machine (see docs/architecture.md)."""

    IDLE = "IDLE"
    TRACKING = "TRACKING"
    FOLLOWING = "FOLLOWING"
    LOST = "LOST"
    HOLD = "HOLD"


class FlightMode(str, Enum):
    """Autopilot flight modes as the app sees them: MAVSDK's FlightMode names, plus LOITER,
    ArduCopter's pilot hold, which MAVSDK reports as HOLD like BRAKE (the app's hold)."""

    UNKNOWN = "UNKNOWN"
    READY = "READY"
    TAKEOFF = "TAKEOFF"
    HOLD = "HOLD"
    MISSION = "MISSION"
    RETURN_TO_LAUNCH = "RETURN_TO_LAUNCH"
    LAND = "LAND"
    OFFBOARD = "OFFBOARD"
    FOLLOW_ME = "FOLLOW_ME"
    MANUAL = "MANUAL"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    ACRO = "ACRO"
    STABILIZED = "STABILIZED"
    RATTITUDE = "RATTITUDE"
    LOITER = "LOITER"


@dataclass(frozen=True)
class Frame:
    """One camera frame: BGR uint8 image, capture time on the monotonic clock, sequence index."""

    index: int
    t_capture_s: float
    image_bgr: np.ndarray

    @property
    def width_px(self) -> int:
        """Image width in pixels."""
        return int(self.image_bgr.shape[1])

    @property
    def height_px(self) -> int:
        """Image height in pixels."""
        return int(self.image_bgr.shape[0])


@dataclass(frozen=True)
class VelocityCommand:
    """A body-frame (heading) velocity setpoint, as MAVSDK's VelocityBodyYawspeed."""

    forward_m_s: float = 0.0
    right_m_s: float = 0.0
    down_m_s: float = 0.0
    yaw_rate_deg_s: float = 0.0

    @staticmethod
    def zero() -> VelocityCommand:
        """The all-zero command: hover in place."""
        return VelocityCommand()

    @property
    def is_zero(self) -> bool:
        """True when every component is exactly zero."""
        return (
            self.forward_m_s == 0.0
            and self.right_m_s == 0.0
            and self.down_m_s == 0.0
            and self.yaw_rate_deg_s == 0.0
        )

    @property
    def is_finite(self) -> bool:
        """True when no component is NaN or infinite."""
        return all(
            math.isfinite(v)
            for v in (self.forward_m_s, self.right_m_s, self.down_m_s, self.yaw_rate_deg_s)
        )

    @property
    def horizontal_speed_m_s(self) -> float:
        """Horizontal speed magnitude."""
        return math.hypot(self.forward_m_s, self.right_m_s)


@dataclass(frozen=True)
class GimbalCommand:
    """Gimbal angular rates (Gimbal Protocol v2's pitch-yaw rates): pitch up +, yaw right +
    relative to the vehicle's heading."""

    pitch_rate_deg_s: float = 0.0
    yaw_rate_deg_s: float = 0.0

    @staticmethod
    def zero() -> GimbalCommand:
        """Hold the gimbal where it is."""
        return GimbalCommand()

    @property
    def is_finite(self) -> bool:
        """True when neither rate is NaN or infinite."""
        return math.isfinite(self.pitch_rate_deg_s) and math.isfinite(self.yaw_rate_deg_s)


@dataclass(frozen=True)
class Telemetry:
    """A snapshot of the vehicle's state as reported by the flight link."""

    t_s: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0
    vel_down_m_s: float = 0.0
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    relative_altitude_m: float = 0.0
    battery_remaining_pct: float = 100.0
    flight_mode: FlightMode = FlightMode.UNKNOWN
    armed: bool = False
    in_air: bool = False
    health_ok: bool = False
    connected: bool = False
    # Added by the flight link: global position, home, battery voltage, stream times.
    latitude_deg: float = 0.0
    longitude_deg: float = 0.0
    absolute_altitude_m: float = 0.0
    home_latitude_deg: float = 0.0
    home_longitude_deg: float = 0.0
    home_absolute_altitude_m: float = 0.0
    home_valid: bool = False
    battery_voltage_v: float = 0.0
    t_position_s: float = 0.0  # monotonic time of the last local position/velocity update
    t_attitude_s: float = 0.0  # monotonic time of the last attitude update
    invalid: str = ""  # streams whose newest item was not finite ("attitude", "position")
    autopilot: str = ""  # "px4", "ardupilot" or "" (not yet known), from the heartbeat
    autopilot_mode: str = ""  # the autopilot's own mode name where the link reads it (GUIDED)
    # A second autopilot on the link (two sources of the autopilot's ids, or its HEARTBEAT
    # changing kind), naming both; empty while there is none. It stays until the link closes.
    link_conflict: str = ""
    # The gimbal (Gimbal Protocol v2), where the link points one: its attitude (pitch from
    # the horizon, up +; yaw from the heading, right +; NaN before the first report), when
    # that was last reported (monotonic), and who controls it: "" nobody or not known,
    # GIMBAL_APP_CONTROLS ("app") this app, else "system S component C".
    gimbal_pitch_deg: float = math.nan
    gimbal_yaw_deg: float = math.nan
    t_gimbal_s: float = 0.0
    gimbal_controller: str = ""

    @property
    def height_m(self) -> float:
        """Height above home, from the local position."""
        return -self.down_m

    @property
    def data_time_s(self) -> float:
        """When the position and attitude that the safety checks judge were last updated.

        The older of ``t_position_s`` and ``t_attitude_s`` where the link stamps them
        (a missing one counts as never), else ``t_s``. Heartbeat-driven fields (mode,
        armed, connected) keep ``t_s`` fresh while position may be frozen, so ``t_s``
        alone cannot tell stale telemetry.
        """
        if self.t_position_s > 0.0 or self.t_attitude_s > 0.0:
            return min(self.t_position_s, self.t_attitude_s)
        return self.t_s


@dataclass(frozen=True)
class TargetEstimate:
    """Where the target is relative to the vehicle, derived from a tracked box.

    Angles are from the camera's optical axis: bearing right positive, elevation down
    positive. Range is horizontal ground distance from the vehicle. Target velocity is
    in NED.
    """

    t_s: float
    box_xywh_px: tuple[float, float, float, float]
    score: float
    bearing_deg: float
    elevation_deg: float
    range_m: float
    range_source: str  # "centre" or "ground" (flat-ground ray casts of the box centre or
    # its bottom) or "box" (box-size fallback)
    error_x_norm: float  # box centre offset from image centre, -1..1 of half-width
    error_y_norm: float  # box centre offset from image centre, -1..1 of half-height
    target_vel_north_m_s: float = 0.0
    target_vel_east_m_s: float = 0.0
    valid: bool = True
    bearing_body_deg: float = math.nan  # horizontal bearing from the vehicle's heading, right +
    target_north_m: float = math.nan  # estimated target ground position, NED from home
    target_east_m: float = math.nan
    vehicle_height_m: float = math.nan  # vehicle height above home when the box was seen
    vehicle_yaw_deg: float = math.nan  # vehicle heading when the box was seen
    # The box centre's line of sight from the horizon when it was seen (deg, up +: a
    # target below the vehicle has a negative one), smoothed as the other angles are.
    los_pitch_deg: float = math.nan


@dataclass(frozen=True)
class TrackUpdate:
    """One tracker result with its timing (also a ``TrackResult``-like value)."""

    generation: int
    frame_index: int
    t_capture_s: float
    t_result_s: float
    box_xywh: tuple[float, float, float, float]
    score: float
    lost: bool
    infer_ms: float
