"""MAVLink telemetry messages built from a snapshot of the sim vehicle."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot.battery import BatteryState
from sim.autopilot.gimbal import (
    GimbalAttitude,
    GimbalConfig,
    GimbalControl,
    quaternion_from_pitch_yaw,
)
from sim.autopilot.modes import LandedState, base_mode
from sim.dynamics import MulticopterState

__all__ = [
    "AUTOPILOT_CAPABILITIES",
    "FLIGHT_SW_VERSION",
    "GIMBAL_DEVICE_COMPID",
    "GIMBAL_DEVICE_ID",
    "GIMBAL_DEVICE_STREAMS",
    "GIMBAL_MESSAGE_IDS",
    "MESSAGE_IDS",
    "ComponentMessage",
    "GimbalSnapshot",
    "Snapshot",
    "build_message",
    "ned_to_global",
]

EARTH_RADIUS_M = 6378137.0
FLIGHT_SW_VERSION = 0x010F04FF  # reads as PX4 1.15.4 (release)
SENSORS_PRESENT = 0x1000002F  # gyro, accel, mag, baro, GPS, pre-arm check
_SENSORS_NO_FIX = 0x0000000F

AUTOPILOT_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
)

MESSAGE_IDS: dict[str, int] = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "GPS_RAW_INT": mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    "BATTERY_STATUS": mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    "ALTITUDE": mavlink.MAVLINK_MSG_ID_ALTITUDE,
    "EKF_STATUS_REPORT": apm.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
}

ARDUPILOT_SW_VERSION = 0x040602FF  # reads as ArduCopter 4.6.2 (official)
# SYS_STATUS bits ArduCopter reports: gyro, accel, mag, baro, GPS, battery, AHRS, pre-arm.
ARDUPILOT_SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x20000 | 0x200000 | 0x10000000
_ARDUPILOT_NO_FIX = ARDUPILOT_SENSORS & ~(0x20 | 0x200000 | 0x10000000)
ARDUPILOT_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
)
# The gimbal device is its own MAVLink component (MAV_COMP_ID_GIMBAL) of system 1; the
# manager (the autopilot, component 1) names it by that component id.
GIMBAL_DEVICE_COMPID = mavlink.MAV_COMP_ID_GIMBAL
GIMBAL_DEVICE_ID = GIMBAL_DEVICE_COMPID
GIMBAL_MESSAGE_IDS: dict[str, int] = {
    "GIMBAL_MANAGER_INFORMATION": mavlink.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION,
    "GIMBAL_MANAGER_STATUS": mavlink.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS,
    "GIMBAL_DEVICE_INFORMATION": mavlink.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION,
    "GIMBAL_DEVICE_ATTITUDE_STATUS": mavlink.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
}
# What the device component (not the autopilot) sends.
GIMBAL_DEVICE_STREAMS = frozenset(
    {"GIMBAL_DEVICE_HEARTBEAT", "GIMBAL_DEVICE_INFORMATION", "GIMBAL_DEVICE_ATTITUDE_STATUS"}
)
# Pitch held to the horizon, yaw following the vehicle or locked to North; no roll axis.
GIMBAL_CAPABILITIES = (
    mavlink.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_AXIS
    | mavlink.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_LOCK
    | mavlink.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_AXIS
    | mavlink.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_FOLLOW
    | mavlink.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_LOCK
    | mavlink.GIMBAL_MANAGER_CAP_FLAGS_SUPPORTS_YAW_IN_EARTH_FRAME
)
_AT_LIMIT_RAD = math.radians(0.1)
# EKF_STATUS_REPORT flags of a healthy EKF with GPS: attitude, velocities, relative and
# absolute horizontal position, vertical position, predicted positions.
EKF_HEALTHY_FLAGS = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512
EKF_ATTITUDE_ONLY = 1 | 1024  # ... and UNINITIALIZED: no position yet
# AUTO, GUIDED, LOITER, RTL, POSHOLD, BRAKE, SMART_RTL: the position controller flies them.
_GUIDED_FLAG_MODES = frozenset({3, 4, 5, 6, 16, 17, 21})


@dataclass(frozen=True)
class GimbalSnapshot:
    """The gimbal and its manager as their messages report them."""

    config: GimbalConfig
    attitude: GimbalAttitude
    control: GimbalControl
    failed: bool  # SIM_GIMBAL_FAIL: the device is silent


class ComponentMessage:
    """A message sent as another component of the vehicle's system (the gimbal device).

    ``MavlinkUdpLink.send`` packs it with the link's encoder; this packs it with the
    component's own (its ids and sequence numbers), one encoder per link.
    """

    def __init__(self, message: Any, encoder: Any) -> None:
        self.message = message
        self.encoder = encoder

    def pack(self, _link_encoder: Any) -> bytes:
        """The message packed as the component."""
        return bytes(self.message.pack(self.encoder))

    def get_type(self) -> str:
        """The wrapped message's type."""
        return str(self.message.get_type())


@dataclass(frozen=True)
class Snapshot:
    """Everything the telemetry needs, taken under the vehicle lock."""

    state: MulticopterState
    reported_mode: Any  # the personality's mode: a Px4Mode or a CopterMode
    armed: bool
    landed_state: LandedState
    health_ok: bool
    home_ned_m: tuple[float, float, float]
    battery: BatteryState
    battery_cells: int
    origin_lat_deg: float
    origin_lon_deg: float
    origin_alt_amsl_m: float
    attitude_nan: bool = False
    autopilot: str = "px4"
    gimbal: GimbalSnapshot | None = None

    @property
    def ardupilot(self) -> bool:
        """Whether the vehicle speaks as ArduCopter."""
        return self.autopilot == "ardupilot"


def ned_to_global(
    north_m: float, east_m: float, down_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """Local NED to latitude, longitude (degrees) and altitude AMSL (m), flat-earth."""
    lat = lat0_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return lat, lon, alt0_m - down_m


def _boot_ms(snap: Snapshot) -> int:
    return int(snap.state.t_s * 1000.0) & 0xFFFFFFFF


def _global(snap: Snapshot, n: float, e: float, d: float) -> tuple[int, int, int]:
    lat, lon, alt = ned_to_global(
        n, e, d, snap.origin_lat_deg, snap.origin_lon_deg, snap.origin_alt_amsl_m
    )
    return round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0)


def _heading_cdeg(yaw_rad: float) -> int:
    return round(math.degrees(yaw_rad) % 360.0 * 100.0) % 36000


def _heartbeat(snap: Snapshot) -> object:
    if snap.ardupilot:
        return _ardupilot_heartbeat(snap)
    if not snap.health_ok:
        status = mavlink.MAV_STATE_BOOT
    elif snap.armed:
        status = mavlink.MAV_STATE_ACTIVE
    else:
        status = mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        base_mode(snap.armed),
        snap.reported_mode.custom_mode,
        status,
        3,
    )


def _ardupilot_heartbeat(snap: Snapshot) -> object:
    if not snap.health_ok:
        status = mavlink.MAV_STATE_BOOT
    elif snap.landed_state is LandedState.ON_GROUND:
        status = mavlink.MAV_STATE_STANDBY
    else:
        status = mavlink.MAV_STATE_ACTIVE
    custom = int(snap.reported_mode.custom_mode)
    flags = (
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        | (mavlink.MAV_MODE_FLAG_GUIDED_ENABLED if custom in _GUIDED_FLAG_MODES else 0)
        | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if snap.armed else 0)
    )
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, custom, status, 3
    )


def _sys_status(snap: Snapshot) -> object:
    present = ARDUPILOT_SENSORS if snap.ardupilot else SENSORS_PRESENT
    if snap.ardupilot:
        # The pre-arm bit is healthy when armed or when the checks pass (ArduPilot's rule).
        health = ARDUPILOT_SENSORS if (snap.health_ok or snap.armed) else _ARDUPILOT_NO_FIX
    else:
        health = SENSORS_PRESENT if snap.health_ok else _SENSORS_NO_FIX
    b = snap.battery
    return mavlink.MAVLink_sys_status_message(
        present,
        present,
        health,
        200,
        int(b.voltage_v * 1000.0),
        int(b.current_a * 100.0),
        round(b.remaining_frac * 100.0),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def _home_position(snap: Snapshot) -> object | None:
    if not snap.health_ok:
        return None
    n, e, d = snap.home_ned_m
    lat, lon, alt = _global(snap, n, e, d)
    return mavlink.MAVLink_home_position_message(
        lat, lon, alt, n, e, d, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(snap.state.t_s * 1e6)
    )


def _extended_sys_state(snap: Snapshot) -> object:
    return mavlink.MAVLink_extended_sys_state_message(0, int(snap.landed_state))


def _local_position(snap: Snapshot) -> object:
    s = snap.state
    return mavlink.MAVLink_local_position_ned_message(
        _boot_ms(snap),
        s.north_m,
        s.east_m,
        s.down_m,
        s.vel_north_m_s,
        s.vel_east_m_s,
        s.vel_down_m_s,
    )


def _attitude(snap: Snapshot) -> object:
    s = snap.state
    if snap.attitude_nan:  # SIM_ATT_NAN: a failing estimator's attitude
        nan = math.nan
        return mavlink.MAVLink_attitude_message(_boot_ms(snap), nan, nan, nan, nan, nan, nan)
    return mavlink.MAVLink_attitude_message(
        _boot_ms(snap),
        s.roll_rad,
        s.pitch_rad,
        s.yaw_rad,
        s.roll_rate_rad_s,
        s.pitch_rate_rad_s,
        s.yaw_rate_rad_s,
    )


def _global_position(snap: Snapshot) -> object | None:
    if not snap.health_ok:
        return None
    s = snap.state
    lat, lon, alt = _global(snap, s.north_m, s.east_m, s.down_m)
    rel = round((snap.home_ned_m[2] - s.down_m) * 1000.0)
    return mavlink.MAVLink_global_position_int_message(
        _boot_ms(snap),
        lat,
        lon,
        alt,
        rel,
        round(s.vel_north_m_s * 100.0),
        round(s.vel_east_m_s * 100.0),
        round(s.vel_down_m_s * 100.0),
        _heading_cdeg(s.yaw_rad),
    )


def _gps_raw(snap: Snapshot) -> object:
    s = snap.state
    lat, lon, alt = _global(snap, s.north_m, s.east_m, s.down_m)
    speed = math.hypot(s.vel_north_m_s, s.vel_east_m_s)
    cog = math.atan2(s.vel_east_m_s, s.vel_north_m_s) if speed > 0.1 else 0.0
    fix = mavlink.GPS_FIX_TYPE_3D_FIX if snap.health_ok else mavlink.GPS_FIX_TYPE_NO_FIX
    return mavlink.MAVLink_gps_raw_int_message(
        int(s.t_s * 1e6),
        fix,
        lat,
        lon,
        alt,
        70,
        100,
        round(speed * 100.0),
        _heading_cdeg(cog) if speed > 0.1 else 65535,
        12 if snap.health_ok else 3,
        alt,
        500,
        800,
        200,
        0,
        0,
    )


def _battery_status(snap: Snapshot) -> object:
    b = snap.battery
    cells = [int(b.cell_voltage_v * 1000.0)] * snap.battery_cells
    voltages = (cells + [65535] * 10)[:10]
    return mavlink.MAVLink_battery_status_message(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LIPO,
        32767,
        voltages,
        int(b.current_a * 100.0),
        int(b.consumed_mah),
        -1,
        round(b.remaining_frac * 100.0),
    )


def _altitude(snap: Snapshot) -> object:
    s = snap.state
    amsl = snap.origin_alt_amsl_m - s.down_m
    rel = snap.home_ned_m[2] - s.down_m
    return mavlink.MAVLink_altitude_message(
        int(s.t_s * 1e6), amsl, amsl, -s.down_m, rel, math.nan, -s.down_m
    )


def _ekf_status(snap: Snapshot) -> object | None:
    if not snap.ardupilot:
        return None
    flags = EKF_HEALTHY_FLAGS if snap.health_ok else EKF_ATTITUDE_ONLY
    return apm.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.05, 0.0, 0.0)


def _gimbal_flags(yaw_lock: bool) -> int:
    """GIMBAL_DEVICE_FLAGS (and the equal GIMBAL_MANAGER_FLAGS) for the gimbal's mode."""
    frame = (
        mavlink.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
        if yaw_lock
        else mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    )
    return mavlink.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | mavlink.GIMBAL_DEVICE_FLAGS_PITCH_LOCK | frame


def _gimbal_limits(config: GimbalConfig) -> tuple[float, float, float, float, float, float]:
    pitch_min, pitch_max = config.pitch_limits_rad
    yaw_min, yaw_max = config.yaw_limits_rad
    return 0.0, 0.0, pitch_min, pitch_max, yaw_min, yaw_max


def _gimbal_manager_information(snap: Snapshot) -> object | None:
    g = snap.gimbal
    if g is None:
        return None
    return mavlink.MAVLink_gimbal_manager_information_message(
        _boot_ms(snap), GIMBAL_CAPABILITIES, GIMBAL_DEVICE_ID, *_gimbal_limits(g.config)
    )


def _gimbal_manager_status(snap: Snapshot) -> object | None:
    g = snap.gimbal
    if g is None:
        return None
    c = g.control
    return mavlink.MAVLink_gimbal_manager_status_message(
        _boot_ms(snap),
        _gimbal_flags(g.attitude.yaw_lock),
        GIMBAL_DEVICE_ID,
        c.primary_sysid,
        c.primary_compid,
        c.secondary_sysid,
        c.secondary_compid,
    )


def _gimbal_device_information(snap: Snapshot) -> object | None:
    g = snap.gimbal
    if g is None or g.failed:
        return None
    return mavlink.MAVLink_gimbal_device_information_message(
        _boot_ms(snap),
        b"siamfollow",
        b"sim 2-axis gimbal",
        b"",
        1,  # firmware 1.0.0 (major in the low byte)
        0,
        0x5157_0154,
        GIMBAL_CAPABILITIES,  # the device flags have the same bits as the manager's
        0,
        *_gimbal_limits(g.config),
        0,  # a separate component: the device id field stays 0
    )


def _gimbal_device_attitude_status(snap: Snapshot) -> object | None:
    g = snap.gimbal
    if g is None or g.failed:
        return None
    a = g.attitude
    # In the frame the flags name: yaw from North when locked, else from the heading.
    yaw, yaw_rate = (
        (a.yaw_ned_rad, a.yaw_ned_rate_rad_s) if a.yaw_lock else (a.yaw_rad, a.yaw_rate_rad_s)
    )
    pitch_min, pitch_max = g.config.pitch_limits_rad
    yaw_min, yaw_max = g.config.yaw_limits_rad
    failure = 0
    if min(a.pitch_rad - pitch_min, pitch_max - a.pitch_rad) < _AT_LIMIT_RAD:
        failure |= mavlink.GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT
    if min(a.yaw_rad - yaw_min, yaw_max - a.yaw_rad) < _AT_LIMIT_RAD:
        failure |= mavlink.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT
    s = snap.state
    return mavlink.MAVLink_gimbal_device_attitude_status_message(
        0,
        0,
        _boot_ms(snap),
        _gimbal_flags(a.yaw_lock),
        list(quaternion_from_pitch_yaw(a.pitch_rad, yaw)),
        # the angular velocity vector in that frame: yaw about z, pitch about the
        # camera's own pitch axis (the frame's y turned by the yaw)
        -a.pitch_rate_rad_s * math.sin(yaw),
        a.pitch_rate_rad_s * math.cos(yaw),
        yaw_rate,
        failure,
        s.yaw_rad,  # delta_yaw: q_earth = q(delta_yaw) * q_vehicle
        s.yaw_rate_rad_s,
        0,  # a separate component: the device id field stays 0
    )


def _gimbal_device_heartbeat(snap: Snapshot) -> object | None:
    g = snap.gimbal
    if g is None or g.failed:
        return None
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )


_BUILDERS = {
    "HEARTBEAT": _heartbeat,
    "SYS_STATUS": _sys_status,
    "HOME_POSITION": _home_position,
    "EXTENDED_SYS_STATE": _extended_sys_state,
    "LOCAL_POSITION_NED": _local_position,
    "ATTITUDE": _attitude,
    "GLOBAL_POSITION_INT": _global_position,
    "GPS_RAW_INT": _gps_raw,
    "BATTERY_STATUS": _battery_status,
    "ALTITUDE": _altitude,
    "EKF_STATUS_REPORT": _ekf_status,
    "GIMBAL_MANAGER_INFORMATION": _gimbal_manager_information,
    "GIMBAL_MANAGER_STATUS": _gimbal_manager_status,
    "GIMBAL_DEVICE_INFORMATION": _gimbal_device_information,
    "GIMBAL_DEVICE_ATTITUDE_STATUS": _gimbal_device_attitude_status,
    "GIMBAL_DEVICE_HEARTBEAT": _gimbal_device_heartbeat,
}


def build_message(name: str, snap: Snapshot) -> object | None:
    """The named stream's message for this snapshot, or None when it has nothing to say."""
    return _BUILDERS[name](snap)


def autopilot_version(uid: int, autopilot: str = "px4") -> object:
    """AUTOPILOT_VERSION as PX4 (or ArduCopter) answers REQUEST_MESSAGE 148."""
    ardupilot = autopilot == "ardupilot"
    return mavlink.MAVLink_autopilot_version_message(
        ARDUPILOT_CAPABILITIES if ardupilot else AUTOPILOT_CAPABILITIES,
        ARDUPILOT_SW_VERSION if ardupilot else FLIGHT_SW_VERSION,
        0,
        0,
        0,
        [0] * 8,
        [0] * 8,
        [0] * 8,
        0,
        0,
        uid,
        [0] * 18,
    )
