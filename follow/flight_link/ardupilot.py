"""ArduCopter as the flight link reads it: its modes from the heartbeat, its health from
SYS_STATUS, EKF_STATUS_REPORT and GPS_RAW_INT.

MAVSDK's own health flags stay false on a real ArduCopter unless its streams are asked
for, and they say nothing of the EKF or the pre-arm checks; MAVSDK also reports LOITER
and BRAKE alike as HOLD. So on ArduPilot the link reads these messages itself (MAVSDK's
``mavlink_direct``) and judges them as ArduPilot means them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

from follow.core.types import FlightMode

__all__ = [
    "COPTER_MODE_NAMES",
    "ArduPilotHealth",
    "flight_mode_from_copter",
]

COPTER_MODE_NAMES: dict[int, str] = mavutil.mode_mapping_acm  # pymavlink's, as in the logs

# As MAVSDK maps them, except LOITER: a pilot's mode, told apart from BRAKE (the app's hold).
_FLIGHT_MODES: dict[int, FlightMode] = {
    0: FlightMode.STABILIZED,
    1: FlightMode.ACRO,
    2: FlightMode.ALTCTL,
    3: FlightMode.MISSION,
    4: FlightMode.OFFBOARD,
    5: FlightMode.LOITER,
    6: FlightMode.RETURN_TO_LAUNCH,
    9: FlightMode.LAND,
    16: FlightMode.POSCTL,
    17: FlightMode.HOLD,
    21: FlightMode.RETURN_TO_LAUNCH,
    22: FlightMode.HOLD,
    23: FlightMode.FOLLOW_ME,
    27: FlightMode.RETURN_TO_LAUNCH,
}

# SYS_STATUS sensor bits (MAV_SYS_STATUS_SENSOR) that must be healthy where enabled.
_SENSORS = (
    (0x1, "gyro"),
    (0x2, "accelerometer"),
    (0x4, "compass"),
    (0x200000, "AHRS"),
)
_PREARM = 0x10000000
# EKF_STATUS_REPORT flags.
_EKF_ATTITUDE = 1
_EKF_VELOCITY_HORIZ = 2
_EKF_POS_HORIZ_ABS = 16
_EKF_POS_VERT_ABS = 32
_EKF_CONST_POS_MODE = 128
_EKF_PRED_POS_HORIZ_ABS = 512
_EKF_UNINITIALIZED = 1024


def flight_mode_from_copter(custom_mode: int) -> FlightMode:
    """The app's flight mode for an ArduCopter ``custom_mode`` (UNKNOWN where none fits)."""
    return _FLIGHT_MODES.get(int(custom_mode), FlightMode.UNKNOWN)


@dataclass
class ArduPilotHealth:
    """The newest SYS_STATUS, EKF_STATUS_REPORT, GPS_RAW_INT and armed flag, judged."""

    sys_status: dict[str, Any] | None = None
    ekf_flags: int | None = None
    gps_fix_type: int | None = None
    armed: bool = False

    def on_message(self, name: str, fields: dict[str, Any]) -> None:
        """Fold one decoded message (its fields by MAVLink name)."""
        if name == "SYS_STATUS":
            self.sys_status = fields
        elif name == "EKF_STATUS_REPORT":
            self.ekf_flags = int(fields.get("flags", 0))
        elif name == "GPS_RAW_INT":
            self.gps_fix_type = int(fields.get("fix_type", 0))
        elif name == "HEARTBEAT":
            self.armed = bool(int(fields.get("base_mode", 0)) & 128)

    @property
    def ok(self) -> bool:
        """Ready to fly: sensors, pre-arm checks, EKF position and a 3D GPS fix."""
        return not self.missing()

    def missing(self) -> list[str]:
        """What is not yet healthy, in words (empty when ``ok``)."""
        missing: list[str] = []
        s = self.sys_status
        if s is None:
            return ["SYS_STATUS (none received)"]
        present = int(s.get("onboard_control_sensors_present", 0))
        enabled = int(s.get("onboard_control_sensors_enabled", 0))
        health = int(s.get("onboard_control_sensors_health", 0))
        for bit, label in _SENSORS:
            if present & enabled & bit and not health & bit:
                missing.append(f"{label} (SYS_STATUS)")
        if present & enabled & _PREARM and not health & _PREARM:
            missing.append("pre-arm checks (SYS_STATUS)")
        flags = self.ekf_flags
        if flags is None:
            missing.append("EKF_STATUS_REPORT (none received)")
        else:
            absolute = (
                _EKF_POS_HORIZ_ABS if self.armed else (_EKF_POS_HORIZ_ABS | _EKF_PRED_POS_HORIZ_ABS)
            )
            if flags & _EKF_UNINITIALIZED or not flags & _EKF_ATTITUDE:
                missing.append("EKF attitude")
            if not flags & _EKF_VELOCITY_HORIZ:
                missing.append("EKF horizontal velocity")
            if not flags & absolute or (self.armed and flags & _EKF_CONST_POS_MODE):
                missing.append("EKF absolute horizontal position")
            if not flags & _EKF_POS_VERT_ABS:
                missing.append("EKF vertical position")
        if self.gps_fix_type is None:
            missing.append("GPS_RAW_INT (none received)")
        elif self.gps_fix_type < 3:
            missing.append(f"GPS 3D fix (fix type {self.gps_fix_type})")
        return missing
