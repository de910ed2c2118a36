"""Build the MAVLink messages a recording stores: telemetry as the vehicle sent it (and its
gimbal's attitude), and our setpoints (and gimbal rates) as the autopilot received them.

Modes are encoded the PX4 way (``custom_mode`` main/sub mode in bits 16-23 and 24-31),
so pymavlink's ``mode_string_v10`` and ground stations name them.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as _M

from follow.core.types import FlightMode, GimbalCommand, Telemetry, VelocityCommand

__all__ = [
    "BODY_VELOCITY_YAW_RATE_MASK",
    "attitude",
    "gimbal_device_attitude_status",
    "gimbal_manager_set_pitchyaw",
    "global_position_int",
    "heartbeat",
    "local_position_ned",
    "px4_custom_mode",
    "velocity_setpoint",
]

# (main mode, sub mode) of PX4's px4_custom_mode.h.
_PX4_MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (1, 0),
    FlightMode.ALTCTL: (2, 0),
    FlightMode.POSCTL: (3, 0),
    FlightMode.READY: (4, 1),
    FlightMode.TAKEOFF: (4, 2),
    FlightMode.HOLD: (4, 3),
    FlightMode.MISSION: (4, 4),
    FlightMode.RETURN_TO_LAUNCH: (4, 5),
    FlightMode.LAND: (4, 6),
    FlightMode.FOLLOW_ME: (4, 8),
    FlightMode.ACRO: (5, 0),
    FlightMode.OFFBOARD: (6, 0),
    FlightMode.STABILIZED: (7, 0),
    FlightMode.RATTITUDE: (8, 0),
}

# Use vx, vy, vz and yaw rate; ignore position, acceleration and yaw.
BODY_VELOCITY_YAW_RATE_MASK = (
    _M.POSITION_TARGET_TYPEMASK_X_IGNORE
    | _M.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | _M.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | _M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | _M.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | _M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | _M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
)

_EARTH_RADIUS_M = 6_378_137.0


def px4_custom_mode(mode: FlightMode) -> int:
    """PX4's ``custom_mode`` for a flight mode (0 for UNKNOWN)."""
    main, sub = _PX4_MODES.get(mode, (0, 0))
    return (main << 16) | (sub << 24)


def heartbeat(mode: FlightMode, armed: bool, in_air: bool) -> _M.MAVLink_heartbeat_message:
    """A PX4 quadrotor HEARTBEAT carrying the mode and the armed flag."""
    base_mode = _M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base_mode |= _M.MAV_MODE_FLAG_SAFETY_ARMED
    status = _M.MAV_STATE_ACTIVE if in_air else _M.MAV_STATE_STANDBY
    return _M.MAVLink_heartbeat_message(
        _M.MAV_TYPE_QUADROTOR, _M.MAV_AUTOPILOT_PX4, base_mode, px4_custom_mode(mode), status, 3
    )


def local_position_ned(t: Telemetry, time_boot_ms: int) -> _M.MAVLink_local_position_ned_message:
    """LOCAL_POSITION_NED from a telemetry snapshot."""
    return _M.MAVLink_local_position_ned_message(
        time_boot_ms, t.north_m, t.east_m, t.down_m, t.vel_north_m_s, t.vel_east_m_s, t.vel_down_m_s
    )


def attitude(t: Telemetry, time_boot_ms: int) -> _M.MAVLink_attitude_message:
    """ATTITUDE (radians; rates unknown, sent as 0)."""
    return _M.MAVLink_attitude_message(
        time_boot_ms, math.radians(t.roll_deg), math.radians(t.pitch_deg), math.radians(t.yaw_deg),
        0.0, 0.0, 0.0,
    )  # fmt: skip


def offset_to_lat_lon(
    origin_lat_deg: float, origin_lon_deg: float, north_m: float, east_m: float
) -> tuple[float, float]:
    """Latitude and longitude of a local offset from an origin (flat earth, short range)."""
    lat = origin_lat_deg + math.degrees(north_m / _EARTH_RADIUS_M)
    lon = origin_lon_deg + math.degrees(
        east_m / (_EARTH_RADIUS_M * math.cos(math.radians(origin_lat_deg)))
    )
    return lat, lon


def _int32(value: float) -> int:
    return max(-(2**31), min(2**31 - 1, round(value)))


def global_position_int(
    t: Telemetry, time_boot_ms: int, lat_deg: float, lon_deg: float, alt_msl_m: float
) -> _M.MAVLink_global_position_int_message:
    """GLOBAL_POSITION_INT (degE7, mm, cm/s, cdeg) from telemetry and a geodetic position."""
    heading_cdeg = round((t.yaw_deg % 360.0) * 100.0) % 36000
    speeds = [max(-32768, min(32767, round(v * 100.0))) for v in
              (t.vel_north_m_s, t.vel_east_m_s, t.vel_down_m_s)]  # fmt: skip
    return _M.MAVLink_global_position_int_message(
        time_boot_ms,
        _int32(lat_deg * 1e7),
        _int32(lon_deg * 1e7),
        _int32(alt_msl_m * 1000.0),
        _int32(t.relative_altitude_m * 1000.0),
        speeds[0],
        speeds[1],
        speeds[2],
        heading_cdeg,
    )


def velocity_setpoint(
    command: VelocityCommand, time_boot_ms: int, target_system: int, target_component: int
) -> _M.MAVLink_set_position_target_local_ned_message:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED: body velocity and yaw rate.

    This is the message MAVSDK's offboard ``set_velocity_body`` sends.
    """
    return _M.MAVLink_set_position_target_local_ned_message(
        time_boot_ms, target_system, target_component, _M.MAV_FRAME_BODY_NED,
        BODY_VELOCITY_YAW_RATE_MASK, 0.0, 0.0, 0.0,
        command.forward_m_s, command.right_m_s, command.down_m_s,
        0.0, 0.0, 0.0, 0.0, math.radians(command.yaw_rate_deg_s),
    )  # fmt: skip


def _pitch_yaw_quaternion(pitch_rad: float, yaw_rad: float) -> list[float]:
    """The rotation yaw, then pitch (no roll) as a quaternion [w, x, y, z]."""
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    return [cp * cy, -sp * sy, sp * cy, cp * sy]


def gimbal_device_attitude_status(
    t: Telemetry, time_boot_ms: int
) -> _M.MAVLink_gimbal_device_attitude_status_message:
    """GIMBAL_DEVICE_ATTITUDE_STATUS: pitch from the horizon, yaw from the heading."""
    q = _pitch_yaw_quaternion(math.radians(t.gimbal_pitch_deg), math.radians(t.gimbal_yaw_deg))
    flags = (
        _M.GIMBAL_DEVICE_FLAGS_ROLL_LOCK
        | _M.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
        | _M.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    )
    nan = math.nan
    return _M.MAVLink_gimbal_device_attitude_status_message(
        0, 0, time_boot_ms, flags, q, nan, nan, nan, 0, nan, nan, 0
    )


def gimbal_manager_set_pitchyaw(
    command: GimbalCommand, target_system: int, target_component: int
) -> _M.MAVLink_gimbal_manager_set_pitchyaw_message:
    """GIMBAL_MANAGER_SET_PITCHYAW with rates only (rad/s; angles NaN), yaw following
    the vehicle: the gimbal rates the app sent."""
    return _M.MAVLink_gimbal_manager_set_pitchyaw_message(
        target_system, target_component, _M.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME, 0,
        math.nan, math.nan, math.radians(command.pitch_rate_deg_s),
        math.radians(command.yaw_rate_deg_s),
    )  # fmt: skip
