"""A stabilised two-axis (pitch, yaw) camera gimbal and who may command it.

Pure and single-threaded, like the commander: the caller commands it and steps it with
the vehicle's heading. The camera is held level: vehicle roll and pitch never move it
(an idealised horizon; a real two-axis gimbal lets the image roll with the vehicle).

Pitch is relative to the horizon, positive up. Yaw is either relative to the vehicle's
heading ("follow", the default) or absolute in NED ("lock"), positive to the right. A
command sets angles or angular rates per axis; a rate integrates the target, clamped to
the limits, and ends (the rate falls to zero) ``rate_timeout_s`` after the last rate
command. The actual angles follow the target through a first-order lag and a slew-rate
limit. Angles in radians unless the name says otherwise.

``GimbalControl`` is the gimbal manager's record of who is in primary and secondary
control, changed by MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.dynamics import wrap_pi

__all__ = [
    "Gimbal",
    "GimbalAttitude",
    "GimbalConfig",
    "GimbalConfigError",
    "GimbalControl",
    "GimbalTarget",
    "pitch_yaw_from_quaternion",
    "quaternion_from_pitch_yaw",
]

_SINGULAR_COS_PITCH = 1e-6


class GimbalConfigError(ValueError):
    """A gimbal configuration value is out of range."""


@dataclass(frozen=True)
class GimbalConfig:
    """The sim gimbal: limits, response and reporting (off unless ``enabled``).

    Yaw limits are relative to the vehicle's heading. ``slew_rate_deg_s`` caps each
    axis's speed, ``lag_time_constant_s`` is the first-order lag toward the target and
    ``attitude_status_rate_hz`` the GIMBAL_DEVICE_ATTITUDE_STATUS rate.
    """

    enabled: bool = False
    pitch_min_deg: float = -90.0
    pitch_max_deg: float = 30.0
    yaw_min_deg: float = -160.0
    yaw_max_deg: float = 160.0
    slew_rate_deg_s: float = 90.0
    lag_time_constant_s: float = 0.08
    rate_timeout_s: float = 1.0
    attitude_status_rate_hz: float = 20.0
    manager_status_rate_hz: float = 1.0
    start_pitch_deg: float = -20.0

    def __post_init__(self) -> None:
        values = {name: getattr(self, name) for name in self.__dataclass_fields__}
        for name, value in values.items():
            if name != "enabled" and not math.isfinite(value):
                raise GimbalConfigError(f"{name} must be finite, got {value}")
        if not -180.0 <= self.pitch_min_deg <= self.pitch_max_deg <= 180.0:
            raise GimbalConfigError(
                f"pitch limits must satisfy -180 <= min <= max <= 180, got "
                f"{self.pitch_min_deg}..{self.pitch_max_deg}"
            )
        if not -180.0 <= self.yaw_min_deg <= 0.0 <= self.yaw_max_deg <= 180.0:
            raise GimbalConfigError(
                f"yaw limits must satisfy -180 <= min <= 0 <= max <= 180, got "
                f"{self.yaw_min_deg}..{self.yaw_max_deg}"
            )
        for name in ("slew_rate_deg_s", "rate_timeout_s", "manager_status_rate_hz"):
            if values[name] <= 0.0:
                raise GimbalConfigError(f"{name} must be > 0, got {values[name]}")
        for name in ("lag_time_constant_s", "attitude_status_rate_hz"):
            if values[name] < 0.0:
                raise GimbalConfigError(f"{name} must be >= 0, got {values[name]}")

    @property
    def pitch_limits_rad(self) -> tuple[float, float]:
        """(min, max) pitch."""
        return math.radians(self.pitch_min_deg), math.radians(self.pitch_max_deg)

    @property
    def yaw_limits_rad(self) -> tuple[float, float]:
        """(min, max) yaw relative to the vehicle."""
        return math.radians(self.yaw_min_deg), math.radians(self.yaw_max_deg)


@dataclass(frozen=True)
class GimbalAttitude:
    """The gimbal's actual attitude and angular rates (yaw both ways)."""

    pitch_rad: float
    yaw_rad: float  # relative to the vehicle's heading
    yaw_ned_rad: float  # absolute, from North
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float  # relative to the vehicle
    yaw_ned_rate_rad_s: float
    yaw_lock: bool  # the mode it is in: yaw held in NED (True) or following the vehicle

    @property
    def pitch_deg(self) -> float:
        """Pitch in degrees."""
        return math.degrees(self.pitch_rad)

    @property
    def yaw_deg(self) -> float:
        """Yaw relative to the vehicle in degrees."""
        return math.degrees(self.yaw_rad)


@dataclass(frozen=True)
class GimbalTarget:
    """What the gimbal is commanded to now: the target angles and any active rates.

    ``yaw_rad`` is in the frame ``yaw_lock`` names (NED when locked, else relative to
    the vehicle). A rate is None when the axis is angle-commanded; a timed-out rate
    reads 0.
    """

    pitch_rad: float
    yaw_rad: float
    yaw_lock: bool
    pitch_rate_rad_s: float | None
    yaw_rate_rad_s: float | None


class _Axis:
    """One axis's target: an angle, or a rate integrating it, with an optional speed cap."""

    def __init__(self, target_rad: float) -> None:
        self.target_rad = target_rad
        self.rate_rad_s: float | None = None
        self.rate_t_s = 0.0
        self.max_speed_rad_s: float | None = None

    def command(self, angle_rad: float | None, rate_rad_s: float | None, t_s: float) -> None:
        if angle_rad is not None:
            self.target_rad = angle_rad
            self.rate_rad_s = None
            speed = abs(rate_rad_s) if rate_rad_s is not None else 0.0
            self.max_speed_rad_s = speed if speed > 0.0 else None
        elif rate_rad_s is not None:
            self.rate_rad_s = rate_rad_s
            self.rate_t_s = t_s
            self.max_speed_rad_s = None

    def integrate(self, dt_s: float, t_s: float, timeout_s: float) -> None:
        if self.rate_rad_s is None:
            return
        if t_s - self.rate_t_s > timeout_s:
            self.rate_rad_s = 0.0
        self.target_rad += self.rate_rad_s * dt_s


def _clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


class Gimbal:
    """The gimbal model: command it, step it, read its attitude (see the module docstring)."""

    def __init__(self, config: GimbalConfig | None = None, vehicle_yaw_rad: float = 0.0) -> None:
        self.config = config or GimbalConfig()
        self._pitch_limits = self.config.pitch_limits_rad
        self._yaw_limits = self.config.yaw_limits_rad
        start_pitch = _clamp(math.radians(self.config.start_pitch_deg), *self._pitch_limits)
        self._t_s = 0.0
        self._vehicle_yaw_rad = vehicle_yaw_rad
        self._pitch = _Axis(start_pitch)
        self._yaw = _Axis(0.0)
        self._yaw_lock = False
        self._pitch_rad = start_pitch
        self._yaw_rel_rad = 0.0
        self._pitch_rate = 0.0
        self._yaw_rel_rate = 0.0
        self._yaw_ned_rate = 0.0
        self.failed = False  # a failed gimbal stays where it is and ignores its targets

    # -- commands -------------------------------------------------------------------------

    def command(
        self,
        pitch_rad: float | None = None,
        yaw_rad: float | None = None,
        pitch_rate_rad_s: float | None = None,
        yaw_rate_rad_s: float | None = None,
        yaw_lock: bool | None = None,
    ) -> None:
        """Set angles and/or rates, axis by axis; None leaves that part unset.

        Per axis: an angle is the new target (with a rate as well, the rate caps the speed
        there); a rate alone turns the axis until the limit or the rate timeout; neither
        keeps what the axis was doing. ``yaw_lock`` True takes ``yaw_rad`` (and the yaw
        rate) in NED, False relative to the vehicle, None keeps the current mode.
        """
        if yaw_lock is not None and yaw_lock != self._yaw_lock:
            self._switch_yaw_frame(yaw_lock)
        self._pitch.command(pitch_rad, pitch_rate_rad_s, self._t_s)
        self._yaw.command(yaw_rad, yaw_rate_rad_s, self._t_s)
        self._clamp_targets()

    def set_angles(self, pitch_rad: float, yaw_rad: float, yaw_lock: bool = False) -> None:
        """Point at these angles (yaw in NED when ``yaw_lock``, else relative)."""
        self.command(pitch_rad=pitch_rad, yaw_rad=yaw_rad, yaw_lock=yaw_lock)

    def set_rates(
        self, pitch_rate_rad_s: float, yaw_rate_rad_s: float, yaw_lock: bool = False
    ) -> None:
        """Turn at these rates until the limits or the rate timeout."""
        self.command(
            pitch_rate_rad_s=pitch_rate_rad_s, yaw_rate_rad_s=yaw_rate_rad_s, yaw_lock=yaw_lock
        )

    def _switch_yaw_frame(self, yaw_lock: bool) -> None:
        """Re-express the yaw target in the other frame, pointing where it pointed."""
        if yaw_lock:
            self._yaw.target_rad = wrap_pi(self._yaw.target_rad + self._vehicle_yaw_rad)
        else:
            self._yaw.target_rad = self._relative_goal(self._yaw.target_rad)
        self._yaw_lock = yaw_lock

    def _relative_goal(self, yaw_ned_rad: float) -> float:
        """The reachable yaw relative to the vehicle nearest a NED yaw."""
        return _clamp(wrap_pi(yaw_ned_rad - self._vehicle_yaw_rad), *self._yaw_limits)

    def _clamp_targets(self) -> None:
        """Keep targets within the limits; a locked yaw angle stays as commanded (the
        vehicle may turn to where it can be reached), a locked yaw rate's is clamped."""
        self._pitch.target_rad = _clamp(self._pitch.target_rad, *self._pitch_limits)
        if not self._yaw_lock:
            self._yaw.target_rad = _clamp(self._yaw.target_rad, *self._yaw_limits)
        elif self._yaw.rate_rad_s is not None:
            self._yaw.target_rad = wrap_pi(
                self._relative_goal(self._yaw.target_rad) + self._vehicle_yaw_rad
            )

    # -- stepping -------------------------------------------------------------------------

    def step(self, dt_s: float, vehicle_yaw_rad: float) -> None:
        """Advance ``dt_s`` seconds with the vehicle now at ``vehicle_yaw_rad`` (NED)."""
        if dt_s <= 0.0:
            return
        self._t_s += dt_s
        turned = wrap_pi(vehicle_yaw_rad - self._vehicle_yaw_rad)
        self._vehicle_yaw_rad = vehicle_yaw_rad
        pitch_before, yaw_before = self._pitch_rad, self._yaw_rel_rad
        if self.failed:
            self._pitch.rate_rad_s = None if self._pitch.rate_rad_s is None else 0.0
            self._yaw.rate_rad_s = None if self._yaw.rate_rad_s is None else 0.0
        else:
            if self._yaw_lock:  # stabilised in yaw: the vehicle turns under the camera
                self._yaw_rel_rad = _clamp(self._yaw_rel_rad - turned, *self._yaw_limits)
            timeout = self.config.rate_timeout_s
            self._pitch.integrate(dt_s, self._t_s, timeout)
            self._yaw.integrate(dt_s, self._t_s, timeout)
            self._clamp_targets()
            yaw_goal = (
                self._relative_goal(self._yaw.target_rad)
                if self._yaw_lock
                else self._yaw.target_rad
            )
            self._pitch_rad = self._approach(
                self._pitch_rad, self._pitch.target_rad, self._pitch, dt_s
            )
            self._yaw_rel_rad = self._approach(self._yaw_rel_rad, yaw_goal, self._yaw, dt_s)
        self._pitch_rate = (self._pitch_rad - pitch_before) / dt_s
        self._yaw_rel_rate = (self._yaw_rel_rad - yaw_before) / dt_s
        self._yaw_ned_rate = self._yaw_rel_rate + turned / dt_s

    def _approach(self, actual: float, goal: float, axis: _Axis, dt_s: float) -> float:
        """One step of the first-order lag toward ``goal``, slew-rate limited."""
        tau = self.config.lag_time_constant_s
        gain = 1.0 - math.exp(-dt_s / tau) if tau > 0.0 else 1.0
        speed = math.radians(self.config.slew_rate_deg_s)
        if axis.max_speed_rad_s is not None:
            speed = min(speed, axis.max_speed_rad_s)
        max_step = speed * dt_s
        return actual + _clamp(gain * (goal - actual), -max_step, max_step)

    # -- queries --------------------------------------------------------------------------

    @property
    def yaw_lock(self) -> bool:
        """Whether yaw is held in NED (lock) rather than following the vehicle."""
        return self._yaw_lock

    def attitude(self) -> GimbalAttitude:
        """The actual attitude now."""
        return GimbalAttitude(
            pitch_rad=self._pitch_rad,
            yaw_rad=self._yaw_rel_rad,
            yaw_ned_rad=wrap_pi(self._yaw_rel_rad + self._vehicle_yaw_rad),
            pitch_rate_rad_s=self._pitch_rate,
            yaw_rate_rad_s=self._yaw_rel_rate,
            yaw_ned_rate_rad_s=self._yaw_ned_rate,
            yaw_lock=self._yaw_lock,
        )

    def commanded(self) -> GimbalTarget:
        """The commanded attitude now."""
        return GimbalTarget(
            pitch_rad=self._pitch.target_rad,
            yaw_rad=self._yaw.target_rad,
            yaw_lock=self._yaw_lock,
            pitch_rate_rad_s=self._pitch.rate_rad_s,
            yaw_rate_rad_s=self._yaw.rate_rad_s,
        )


# -- quaternions (w, x, y, z; ZYX Euler with zero roll) ------------------------------------


def quaternion_from_pitch_yaw(
    pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """The rotation yaw-then-pitch (roll zero) as a quaternion (w, x, y, z)."""
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    return cp * cy, -sp * sy, sp * cy, cp * sy


def pitch_yaw_from_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float]:
    """Pitch and yaw of a quaternion (w, x, y, z) as ZYX Euler angles; roll is dropped.

    At pitch +-90 deg, where ZYX yaw is undefined, the yaw of the zero-roll rotation
    nearest ``q`` is taken.
    """
    w, x, y, z = q
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0.0:
        raise ValueError("zero quaternion")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    sin_pitch = _clamp(2.0 * (w * y - z * x), -1.0, 1.0)
    pitch = math.asin(sin_pitch)
    if math.cos(pitch) > _SINGULAR_COS_PITCH:
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    else:
        yaw = wrap_pi(2.0 * math.atan2(z, w))
    return pitch, yaw


# -- control --------------------------------------------------------------------------------

_LEAVE, _SELF, _RELEASE = -1, -2, -3


@dataclass(frozen=True)
class GimbalControl:
    """Who controls the gimbal: (sysid, compid) of the primary and secondary controller.

    0/0 is nobody. Only the primary controller's commands move the gimbal.
    """

    primary_sysid: int = 0
    primary_compid: int = 0
    secondary_sysid: int = 0
    secondary_compid: int = 0

    def is_primary(self, sysid: int, compid: int) -> bool:
        """Whether (sysid, compid) is in primary control."""
        return (sysid, compid) == (self.primary_sysid, self.primary_compid) and sysid != 0

    def configured(
        self,
        sender: tuple[int, int],
        primary: tuple[float, float],
        secondary: tuple[float, float],
    ) -> GimbalControl:
        """The control after MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE from ``sender``.

        Each id is 0 (nobody), an id, -1 (leave unchanged; NaN too), -2 (the sender's
        own) or -3 (release: nobody, if the sender holds that role, else unchanged).
        ValueError for anything else.
        """
        p_sys, p_comp = _configure_role((self.primary_sysid, self.primary_compid), primary, sender)
        s_sys, s_comp = _configure_role(
            (self.secondary_sysid, self.secondary_compid), secondary, sender
        )
        return GimbalControl(p_sys, p_comp, s_sys, s_comp)


def _configure_role(
    current: tuple[int, int], wanted: tuple[float, float], sender: tuple[int, int]
) -> tuple[int, int]:
    codes = [_LEAVE if math.isnan(v) else v for v in wanted]
    for value, top in zip(codes, (255, 255), strict=True):
        if value != int(value) or not (_RELEASE <= value <= top):
            raise ValueError(f"bad gimbal controller id {value}")
    if _RELEASE in codes:
        return (0, 0) if current == sender else current
    ids = []
    for value, own, now in zip(codes, sender, current, strict=True):
        ids.append(now if value == _LEAVE else own if value == _SELF else int(value))
    return ids[0], ids[1]
