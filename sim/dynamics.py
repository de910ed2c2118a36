"""Multicopter dynamics as a PX4 position/velocity controller makes it behave.

The model is kinematic with controller-shaped response, not rigid-body physics:

- Horizontal and vertical velocity follow their setpoints through a first-order lag
  with acceleration and jerk limits; yaw follows a rate setpoint with a lag and a yaw
  acceleration limit. Position setpoints (hold, takeoff, return) go through a braking
  position loop into the same velocity loop.
- Roll and pitch come from the horizontal thrust needed to produce the acceleration
  and to push against the air drag (so the vehicle leans into the wind).
- Wind: a mean plus Ornstein-Uhlenbeck gusts. The velocity controller carries an
  integrator-like wind estimate, so steady wind is rejected and gusts leak through as
  velocity errors.
- Imperfections seen on a real PX4: horizontal velocity setpoints are tracked at
  ``speed_tracking_ratio`` of their value, and in velocity control the vertical speed
  carries a slow random bias, so the altitude drifts when ``down`` is 0.

Everything is deterministic from the seed and the sequence of ``step`` calls.
Frames: NED world, FRD body, angles in radians unless the name says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from follow.core import Pose

__all__ = [
    "ControlTarget",
    "DynamicsConfig",
    "DynamicsError",
    "Multicopter",
    "MulticopterState",
    "WindConfig",
    "wrap_pi",
]

GRAVITY_M_S2 = 9.80665


class DynamicsError(ValueError):
    """A dynamics or wind configuration value is out of range."""


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise DynamicsError(message)


@dataclass(frozen=True)
class DynamicsConfig:
    """Response limits and imperfections of the simulated multicopter.

    Defaults are those of a small PX4 quadrotor (MPC_* defaults) with the imperfections
    a real PX4 v1.16 SITL showed under MAVSDK offboard.
    """

    velocity_time_constant_s: float = 0.35  # horizontal velocity lag
    max_accel_xy_m_s2: float = 3.0  # MPC_ACC_HOR
    max_jerk_xy_m_s3: float = 8.0  # MPC_JERK_MAX
    max_speed_xy_m_s: float = 12.0  # MPC_XY_VEL_MAX
    vertical_time_constant_s: float = 0.4
    max_accel_z_m_s2: float = 4.0  # MPC_ACC_UP_MAX
    max_climb_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    max_descent_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN
    yaw_time_constant_s: float = 0.12
    max_yaw_rate_deg_s: float = 200.0  # MC_YAWRATE_MAX
    max_yaw_accel_deg_s2: float = 360.0
    auto_yaw_rate_deg_s: float = 45.0  # MPC_YAWRAUTO_MAX, for yaw-angle targets
    max_tilt_deg: float = 35.0  # MPC_TILTMAX_AIR
    position_gain_1_s: float = 0.95  # MPC_XY_P / MPC_Z_P
    yaw_gain_1_s: float = 2.8  # MC_YAW_P
    drag_1_s: float = 0.25  # air drag per unit air-relative speed
    wind_integrator_tau_s: float = 1.5  # how fast the controller learns the wind
    speed_tracking_ratio: float = 0.78  # horizontal velocity setpoints tracked at this ratio
    altitude_drift_std_m_s: float = 0.15  # vertical-speed bias in velocity control
    altitude_drift_tau_s: float = 4.0

    def __post_init__(self) -> None:
        for name in (
            "velocity_time_constant_s",
            "max_accel_xy_m_s2",
            "max_jerk_xy_m_s3",
            "max_speed_xy_m_s",
            "vertical_time_constant_s",
            "max_accel_z_m_s2",
            "max_climb_m_s",
            "max_descent_m_s",
            "yaw_time_constant_s",
            "max_yaw_rate_deg_s",
            "max_yaw_accel_deg_s2",
            "auto_yaw_rate_deg_s",
            "position_gain_1_s",
            "yaw_gain_1_s",
            "wind_integrator_tau_s",
            "altitude_drift_tau_s",
        ):
            value = getattr(self, name)
            _require(math.isfinite(value) and value > 0.0, f"{name} must be > 0, got {value}")
        _require(
            0.0 < self.max_tilt_deg < 89.0,
            f"max_tilt_deg must be in (0, 89), got {self.max_tilt_deg}",
        )
        _require(self.drag_1_s >= 0.0, f"drag_1_s must be >= 0, got {self.drag_1_s}")
        _require(
            0.0 < self.speed_tracking_ratio <= 1.5,
            f"speed_tracking_ratio must be in (0, 1.5], got {self.speed_tracking_ratio}",
        )
        _require(
            self.altitude_drift_std_m_s >= 0.0,
            f"altitude_drift_std_m_s must be >= 0, got {self.altitude_drift_std_m_s}",
        )

    @staticmethod
    def ideal() -> DynamicsConfig:
        """The same response limits with every imperfection switched off."""
        return DynamicsConfig(speed_tracking_ratio=1.0, altitude_drift_std_m_s=0.0)


@dataclass(frozen=True)
class WindConfig:
    """Mean wind (NED, m/s) plus Ornstein-Uhlenbeck gusts of the given std and time constant."""

    mean_north_m_s: float = 0.0
    mean_east_m_s: float = 0.0
    gust_std_m_s: float = 0.0
    gust_tau_s: float = 2.0

    def __post_init__(self) -> None:
        _require(self.gust_std_m_s >= 0.0, f"gust_std_m_s must be >= 0, got {self.gust_std_m_s}")
        _require(self.gust_tau_s > 0.0, f"gust_tau_s must be > 0, got {self.gust_tau_s}")
        _require(
            math.isfinite(self.mean_north_m_s) and math.isfinite(self.mean_east_m_s),
            "mean wind must be finite",
        )


@dataclass(frozen=True)
class ControlTarget:
    """What the flight controller is asked to do this step.

    Horizontal: a velocity (``vel_north_m_s``, ``vel_east_m_s``) or, when
    ``hold_north_m``/``hold_east_m`` are set, a position. Vertical: ``vel_down_m_s`` or,
    when ``hold_down_m`` is set, a position. Yaw: ``yaw_rate_rad_s`` or, when ``yaw_rad``
    is set, an angle. ``offboard_velocity`` marks setpoints that come from an offboard
    velocity stream (they get the under-tracking and the altitude drift).
    ``max_speed_xy_m_s``/``max_climb_m_s``/``max_descent_m_s`` cap the position loop.
    """

    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0
    vel_down_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    hold_north_m: float | None = None
    hold_east_m: float | None = None
    hold_down_m: float | None = None
    yaw_rad: float | None = None
    max_speed_xy_m_s: float | None = None
    max_climb_m_s: float | None = None
    max_descent_m_s: float | None = None
    offboard_velocity: bool = False


@dataclass(frozen=True)
class MulticopterState:
    """A snapshot of the vehicle's true state."""

    t_s: float
    north_m: float
    east_m: float
    down_m: float
    vel_north_m_s: float
    vel_east_m_s: float
    vel_down_m_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    motors_on: bool
    on_ground: bool
    wind_north_m_s: float
    wind_east_m_s: float

    @property
    def pose(self) -> Pose:
        """The pose as the camera model takes it."""
        return Pose(
            self.north_m, self.east_m, self.down_m, self.roll_rad, self.pitch_rad, self.yaw_rad
        )

    @property
    def height_m(self) -> float:
        """Height above the ground plane."""
        return -self.down_m

    @property
    def armed(self) -> bool:
        """Motors running (the autopilot's armed state)."""
        return self.motors_on

    @property
    def landed(self) -> bool:
        """Resting on the ground (the commander adds the land-detector delay)."""
        return self.on_ground


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class Multicopter:
    """The simulated vehicle. Call ``set_target`` and ``step`` from one thread."""

    def __init__(
        self,
        config: DynamicsConfig | None = None,
        wind: WindConfig | None = None,
        seed: int = 0,
        start_north_m: float = 0.0,
        start_east_m: float = 0.0,
        start_yaw_rad: float = 0.0,
        ground_down_m: float = 0.0,
    ) -> None:
        self.config = config or DynamicsConfig()
        self.wind = wind or WindConfig()
        self._rng = np.random.default_rng(seed)
        self._ground_down_m = ground_down_m
        self._t_s = 0.0
        self._pos = [start_north_m, start_east_m, ground_down_m]
        self._vel = [0.0, 0.0, 0.0]
        self._acc_xy = [0.0, 0.0]
        self._acc_z = 0.0
        self._yaw = wrap_pi(start_yaw_rad)
        self._yaw_rate = 0.0
        self._roll = 0.0
        self._pitch = 0.0
        self._roll_rate = 0.0
        self._pitch_rate = 0.0
        self._gust = [0.0, 0.0]
        self._wind_estimate = [self.wind.mean_north_m_s, self.wind.mean_east_m_s]
        self._drift_m_s = 0.0
        self._motors_on = False
        self._target = ControlTarget()

    # -- inputs ---------------------------------------------------------------------------

    def set_motors(self, on: bool) -> None:
        """Spin the motors up (armed) or stop them (disarmed: the vehicle falls)."""
        self._motors_on = on

    def set_target(self, target: ControlTarget) -> None:
        """The controller setpoint used from the next step on."""
        self._target = target

    # -- outputs --------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        """Simulated time since construction."""
        return self._t_s

    @property
    def on_ground(self) -> bool:
        """True when resting on the ground plane."""
        return self._pos[2] >= self._ground_down_m - 1e-3 and self._vel[2] >= -1e-3

    def state(self) -> MulticopterState:
        """The current true state."""
        wind_n, wind_e = self._wind_now()
        return MulticopterState(
            t_s=self._t_s,
            north_m=self._pos[0],
            east_m=self._pos[1],
            down_m=self._pos[2],
            vel_north_m_s=self._vel[0],
            vel_east_m_s=self._vel[1],
            vel_down_m_s=self._vel[2],
            roll_rad=self._roll,
            pitch_rad=self._pitch,
            yaw_rad=self._yaw,
            roll_rate_rad_s=self._roll_rate,
            pitch_rate_rad_s=self._pitch_rate,
            yaw_rate_rad_s=self._yaw_rate,
            motors_on=self._motors_on,
            on_ground=self.on_ground,
            wind_north_m_s=wind_n,
            wind_east_m_s=wind_e,
        )

    # -- integration ----------------------------------------------------------------------

    def step(self, dt_s: float) -> None:
        """Advance the simulation by ``dt_s`` seconds (small: 5-10 ms)."""
        if not dt_s > 0.0:
            raise DynamicsError(f"dt_s must be > 0, got {dt_s}")
        self._step_wind(dt_s)
        if self._motors_on:
            self._step_flying(dt_s)
        else:
            self._step_unpowered(dt_s)
        self._t_s += dt_s

    def _wind_now(self) -> tuple[float, float]:
        return (
            self.wind.mean_north_m_s + self._gust[0],
            self.wind.mean_east_m_s + self._gust[1],
        )

    def _step_wind(self, dt_s: float) -> None:
        w = self.wind
        if w.gust_std_m_s > 0.0:
            decay = math.exp(-dt_s / w.gust_tau_s)
            kick = w.gust_std_m_s * math.sqrt(1.0 - decay * decay)
            noise = self._rng.standard_normal(2)
            self._gust = [
                self._gust[0] * decay + kick * float(noise[0]),
                self._gust[1] * decay + kick * float(noise[1]),
            ]

    def _step_unpowered(self, dt_s: float) -> None:
        """Motors off: free fall with drag, resting once on the ground."""
        c = self.config
        wind_n, wind_e = self._wind_now()
        if self.on_ground:
            self._vel = [0.0, 0.0, 0.0]
            self._acc_xy = [0.0, 0.0]
            self._acc_z = 0.0
        else:
            self._vel[0] += c.drag_1_s * (wind_n - self._vel[0]) * dt_s
            self._vel[1] += c.drag_1_s * (wind_e - self._vel[1]) * dt_s
            self._vel[2] += (GRAVITY_M_S2 - c.drag_1_s * self._vel[2]) * dt_s
            self._integrate_position(dt_s)
        self._yaw_rate = 0.0
        self._set_attitude(0.0, 0.0, dt_s)

    def _step_flying(self, dt_s: float) -> None:
        c = self.config
        t = self._target
        vel_sp_n, vel_sp_e = self._horizontal_velocity_setpoint(t)
        vel_sp_d = self._vertical_velocity_setpoint(t, dt_s)
        if self.on_ground and vel_sp_d >= 0.0:
            # Resting on the ground: no lift-off, no sliding, no turning.
            self._vel = [0.0, 0.0, 0.0]
            self._acc_xy = [0.0, 0.0]
            self._acc_z = 0.0
            self._yaw_rate = 0.0
            self._set_attitude(0.0, 0.0, dt_s)
            return

        # Horizontal velocity loop: lag -> acceleration limit -> jerk limit.
        want_n = (vel_sp_n - self._vel[0]) / c.velocity_time_constant_s
        want_e = (vel_sp_e - self._vel[1]) / c.velocity_time_constant_s
        norm = math.hypot(want_n, want_e)
        if norm > c.max_accel_xy_m_s2:
            want_n *= c.max_accel_xy_m_s2 / norm
            want_e *= c.max_accel_xy_m_s2 / norm
        max_da = c.max_jerk_xy_m_s3 * dt_s
        self._acc_xy[0] += _clip(want_n - self._acc_xy[0], max_da)
        self._acc_xy[1] += _clip(want_e - self._acc_xy[1], max_da)

        # Vertical velocity loop.
        want_d = (vel_sp_d - self._vel[2]) / c.vertical_time_constant_s
        self._acc_z = _clip(want_d, c.max_accel_z_m_s2)

        # Wind: the controller's wind estimate lags the true wind; the gap pushes us.
        wind_n, wind_e = self._wind_now()
        gain = dt_s / c.wind_integrator_tau_s
        self._wind_estimate[0] += (wind_n - self._wind_estimate[0]) * gain
        self._wind_estimate[1] += (wind_e - self._wind_estimate[1]) * gain
        dist_n = c.drag_1_s * (wind_n - self._wind_estimate[0])
        dist_e = c.drag_1_s * (wind_e - self._wind_estimate[1])

        self._vel[0] += (self._acc_xy[0] + dist_n) * dt_s
        self._vel[1] += (self._acc_xy[1] + dist_e) * dt_s
        self._vel[2] += self._acc_z * dt_s
        self._integrate_position(dt_s)
        self._step_yaw(t, dt_s)

        # Tilt: thrust must give the commanded acceleration and cancel the drag.
        thrust_n = self._acc_xy[0] + c.drag_1_s * (self._vel[0] - self._wind_estimate[0])
        thrust_e = self._acc_xy[1] + c.drag_1_s * (self._vel[1] - self._wind_estimate[1])
        cy, sy = math.cos(self._yaw), math.sin(self._yaw)
        fwd = cy * thrust_n + sy * thrust_e
        right = -sy * thrust_n + cy * thrust_e
        max_tilt = math.radians(c.max_tilt_deg)
        g_eff = max(GRAVITY_M_S2 - self._acc_z, 1.0)
        pitch = _clip(-math.atan2(fwd, g_eff), max_tilt)
        roll = _clip(math.atan2(right * math.cos(pitch), g_eff), max_tilt)
        if self.on_ground:
            roll = pitch = 0.0
        self._set_attitude(roll, pitch, dt_s)

    def _horizontal_velocity_setpoint(self, t: ControlTarget) -> tuple[float, float]:
        c = self.config
        if t.hold_north_m is not None and t.hold_east_m is not None:
            err_n = t.hold_north_m - self._pos[0]
            err_e = t.hold_east_m - self._pos[1]
            dist = math.hypot(err_n, err_e)
            limit = min(c.max_speed_xy_m_s, t.max_speed_xy_m_s or c.max_speed_xy_m_s)
            speed = min(
                c.position_gain_1_s * dist, math.sqrt(1.2 * c.max_accel_xy_m_s2 * dist), limit
            )
            if dist < 1e-9:
                return 0.0, 0.0
            return err_n / dist * speed, err_e / dist * speed
        vn, ve = t.vel_north_m_s, t.vel_east_m_s
        if t.offboard_velocity:
            vn *= c.speed_tracking_ratio
            ve *= c.speed_tracking_ratio
        speed = math.hypot(vn, ve)
        cap = t.max_speed_xy_m_s or c.max_speed_xy_m_s  # the autopilot's limit, if it says
        if speed > cap:
            vn *= cap / speed
            ve *= cap / speed
        return vn, ve

    def _vertical_velocity_setpoint(self, t: ControlTarget, dt_s: float) -> float:
        c = self.config
        climb = min(c.max_climb_m_s, t.max_climb_m_s or c.max_climb_m_s)
        descent = min(c.max_descent_m_s, t.max_descent_m_s or c.max_descent_m_s)
        if t.hold_down_m is not None:
            err = t.hold_down_m - self._pos[2]
            limit = descent if err > 0.0 else climb
            speed = min(
                c.position_gain_1_s * abs(err), math.sqrt(1.2 * c.max_accel_z_m_s2 * abs(err))
            )
            return math.copysign(min(speed, limit), err)
        vd = t.vel_down_m_s
        if t.offboard_velocity and c.altitude_drift_std_m_s > 0.0:
            decay = math.exp(-dt_s / c.altitude_drift_tau_s)
            kick = c.altitude_drift_std_m_s * math.sqrt(1.0 - decay * decay)
            self._drift_m_s = self._drift_m_s * decay + kick * float(self._rng.standard_normal())
            if not self.on_ground:  # the bias never lifts the vehicle off by itself
                vd += self._drift_m_s
        return max(-climb, min(descent, vd))

    def _step_yaw(self, t: ControlTarget, dt_s: float) -> None:
        c = self.config
        if t.yaw_rad is not None:
            auto = math.radians(c.auto_yaw_rate_deg_s)
            rate_sp = _clip(c.yaw_gain_1_s * wrap_pi(t.yaw_rad - self._yaw), auto)
        else:
            rate_sp = t.yaw_rate_rad_s
        rate_sp = _clip(rate_sp, math.radians(c.max_yaw_rate_deg_s))
        if self.on_ground:
            rate_sp = 0.0
        want = (rate_sp - self._yaw_rate) / c.yaw_time_constant_s
        self._yaw_rate += _clip(want, math.radians(c.max_yaw_accel_deg_s2)) * dt_s
        self._yaw = wrap_pi(self._yaw + self._yaw_rate * dt_s)

    def _set_attitude(self, roll: float, pitch: float, dt_s: float) -> None:
        self._roll_rate = (roll - self._roll) / dt_s
        self._pitch_rate = (pitch - self._pitch) / dt_s
        self._roll, self._pitch = roll, pitch

    def _integrate_position(self, dt_s: float) -> None:
        for i in range(3):
            self._pos[i] += self._vel[i] * dt_s
        if self._pos[2] > self._ground_down_m:
            self._pos[2] = self._ground_down_m
            if self._vel[2] > 0.0:
                self._vel[2] = 0.0
                self._acc_z = 0.0
            # Friction on the ground: no sliding.
            self._vel[0] = self._vel[1] = 0.0
            self._acc_xy = [0.0, 0.0]
