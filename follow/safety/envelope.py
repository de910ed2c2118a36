"""The flight envelope as one pure function: a command in, a command within limits out.

Used only by ``follow.safety.supervisor.SafetySupervisor.filter`` (the one owner of the envelope).
Order: the hard limits (speeds, yaw rate, height band, geofence) bound the request; the
acceleration limits move the previous output toward it; the hard limits apply again, so
they hold even when the vehicle moved (they only ever shrink a component toward zero, so
a stop demanded by a limit is never delayed by the acceleration limit).
"""

from __future__ import annotations

import math

from follow.config.safety import SafetyConfig
from follow.control.pid import clamp
from follow.core.types import Telemetry, VelocityCommand

__all__ = ["clip_to_envelope", "telemetry_is_finite"]


def telemetry_is_finite(telemetry: Telemetry) -> bool:
    """True when position and heading are usable numbers."""
    return all(
        math.isfinite(v)
        for v in (telemetry.north_m, telemetry.east_m, telemetry.down_m, telemetry.yaw_deg)
    )


def clip_to_envelope(
    command: VelocityCommand,
    telemetry: Telemetry,
    config: SafetyConfig,
    previous: VelocityCommand,
    dt_s: float,
) -> VelocityCommand:
    """``command`` bounded by the envelope; zero when the command or telemetry is unusable."""
    if not command.is_finite or not telemetry_is_finite(telemetry) or not previous.is_finite:
        return VelocityCommand.zero()
    dt = dt_s if math.isfinite(dt_s) and dt_s > 0.0 else 0.0
    target = _hard_limited(command, telemetry, config)
    return _hard_limited(_accel_limited(target, previous, config, dt), telemetry, config)


def _hard_limited(
    command: VelocityCommand, telemetry: Telemetry, config: SafetyConfig
) -> VelocityCommand:
    forward, right = command.forward_m_s, command.right_m_s
    yaw = clamp(command.yaw_rate_deg_s, -config.max_yaw_rate_deg_s, config.max_yaw_rate_deg_s)
    height = telemetry.height_m
    max_up = (config.max_height_m - height) / config.brake_time_s
    max_sink = (height - config.min_height_m) / config.brake_time_s
    down = clamp(
        command.down_m_s,
        -max(0.0, min(config.max_vertical_speed_m_s, max_up)),
        max(0.0, min(config.max_vertical_speed_m_s, max_sink)),
    )
    speed = math.hypot(forward, right)
    if speed > config.max_horizontal_speed_m_s:
        scale = config.max_horizontal_speed_m_s / speed
        forward, right = forward * scale, right * scale
    forward, right = _geofence(forward, right, telemetry, config)
    return VelocityCommand(forward_m_s=forward, right_m_s=right, down_m_s=down, yaw_rate_deg_s=yaw)


def _accel_limited(
    command: VelocityCommand, previous: VelocityCommand, config: SafetyConfig, dt: float
) -> VelocityCommand:
    d_forward = command.forward_m_s - previous.forward_m_s
    d_right = command.right_m_s - previous.right_m_s
    step = math.hypot(d_forward, d_right)
    limit = config.max_horizontal_accel_m_s2 * dt
    if step > limit:
        d_forward, d_right = d_forward * limit / step, d_right * limit / step
    v_limit = config.max_vertical_accel_m_s2 * dt
    y_limit = config.max_yaw_accel_deg_s2 * dt
    return VelocityCommand(
        forward_m_s=previous.forward_m_s + d_forward,
        right_m_s=previous.right_m_s + d_right,
        down_m_s=previous.down_m_s + clamp(command.down_m_s - previous.down_m_s, -v_limit, v_limit),
        yaw_rate_deg_s=previous.yaw_rate_deg_s
        + clamp(command.yaw_rate_deg_s - previous.yaw_rate_deg_s, -y_limit, y_limit),
    )


def _geofence(
    forward: float, right: float, telemetry: Telemetry, config: SafetyConfig
) -> tuple[float, float]:
    """Remove the outward velocity beyond what the distance left to the fence allows."""
    distance = math.hypot(telemetry.north_m, telemetry.east_m)
    if distance < 1e-6:
        return forward, right
    yaw = math.radians(telemetry.yaw_deg)
    cy, sy = math.cos(yaw), math.sin(yaw)
    v_north, v_east = forward * cy - right * sy, forward * sy + right * cy
    r_north, r_east = telemetry.north_m / distance, telemetry.east_m / distance
    outward = v_north * r_north + v_east * r_east
    allowed = max(0.0, (config.geofence_radius_m - distance) / config.brake_time_s)
    if outward <= allowed:
        return forward, right
    excess = outward - allowed
    v_north, v_east = v_north - excess * r_north, v_east - excess * r_east
    return v_north * cy + v_east * sy, -v_north * sy + v_east * cy
