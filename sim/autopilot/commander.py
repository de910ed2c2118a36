"""The PX4-like commander: arming, modes, takeoff, land, return, offboard and failsafes.

Pure and single-threaded: the caller passes commands and steps it; time is the
multicopter's simulated time. ``SimVehicle`` wraps it in a lock and threads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from sim.autopilot.battery import Battery, BatteryState
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.modes import LandedState, Px4Mode
from sim.autopilot.params import ParamStore
from sim.dynamics import ControlTarget, Multicopter, MulticopterState

__all__ = ["Commander", "MavResult", "OffboardSetpoint"]

_TAKEOFF_REACHED_M = 0.1
_IN_AIR_HEIGHT_M = 0.3
_HOLD_CAPTURE_SPEED_M_S = 0.3
_LAND_SLOW_HEIGHT_M = 5.0  # MPC_LAND_ALT2
_LAND_FAST_HEIGHT_M = 10.0  # MPC_LAND_ALT1


class MavResult(IntEnum):
    """MAV_RESULT values used in COMMAND_ACK."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


@dataclass(frozen=True)
class OffboardSetpoint:
    """A decoded offboard setpoint in local NED.

    Velocity setpoints carry ``vel_*``; position setpoints carry ``north_m``/``east_m``/
    ``down_m``. Yaw is a rate (``yaw_rate_rad_s``) or an angle (``yaw_rad``) or neither
    (hold the current heading).
    """

    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0
    vel_down_m_s: float = 0.0
    yaw_rate_rad_s: float | None = None
    yaw_rad: float | None = None
    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None


class Commander:
    """Mode logic and failsafes of a PX4 multicopter, driving a :class:`Multicopter`."""

    def __init__(self, vehicle: Multicopter, params: ParamStore, config: AutopilotConfig) -> None:
        self.vehicle = vehicle
        self.params = params
        self.config = config
        self.battery = Battery(
            config.battery_capacity_mah, config.battery_cells, config.hover_current_a
        )
        start = vehicle.state()
        self.home_ned_m = (start.north_m, start.east_m, start.down_m)
        self.mode = Px4Mode.HOLD
        self.armed = False
        self.landed_state = LandedState.ON_GROUND
        self.mode_log: list[tuple[float, Any]] = [(start.t_s, self.mode)]  # wire modes
        self._setpoint: OffboardSetpoint | None = None
        self._setpoint_t_s = -math.inf
        self._offboard_failsafe = False  # in a failsafe mode entered from offboard
        self._battery_level = "ok"
        self.battery_failsafes = 0
        self._next_failsafe_check_s = 0.0
        self._hold_point: tuple[float, float, float] | None = None
        self._hold_yaw_rad = start.yaw_rad
        self._takeoff_point: tuple[float, float, float] = self.home_ned_m
        self._armed_t_s = 0.0
        self._took_off = False
        self._on_ground_since_s: float | None = start.t_s
        self._landed_since_s: float | None = None
        self._takeoff_t_s = 0.0
        self._rtl_phase = "climb"
        self._rtl_down_m = start.down_m
        self._entry_point = (start.north_m, start.east_m, start.down_m)

    # -- queries --------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        """Simulated time."""
        return self.vehicle.t_s

    @property
    def wire_mode(self) -> Px4Mode:
        """The mode the heartbeat carries (the personality's; PX4's is the behaviour)."""
        return self.mode

    @property
    def health_ok(self) -> bool:
        """GPS and estimator ready (after the boot delay), as PX4's pre-arm checks."""
        return self.t_s >= self.config.boot_health_delay_s

    @property
    def in_air(self) -> bool:
        """True between lift-off and touchdown."""
        return self.landed_state in (LandedState.IN_AIR, LandedState.LANDING, LandedState.TAKEOFF)

    def reported_mode(self) -> Any:
        """The mode the heartbeat shows: the mode as it was ``mode_report_delay_s`` ago."""
        cutoff = self.t_s - self.config.mode_report_delay_s
        shown = self.mode_log[0][1]
        for t, mode in self.mode_log:
            if t <= cutoff:
                shown = mode
            else:
                break
        return shown

    def offboard_signal_ok(self) -> bool:
        """A setpoint arrived within COM_OF_LOSS_T."""
        return self.t_s - self._setpoint_t_s <= self.params.get("COM_OF_LOSS_T")

    def battery_state(self) -> BatteryState:
        """The battery readings."""
        return self.battery.state()

    # -- commands -------------------------------------------------------------------------

    def arm(self, force: bool = False) -> MavResult:
        """MAV_CMD_COMPONENT_ARM_DISARM with p1=1."""
        if self.armed:
            return MavResult.ACCEPTED
        if not force and not self.health_ok:
            return MavResult.DENIED
        if self._offboard_blocks_arming():
            return MavResult.DENIED
        self.armed = True
        self.vehicle.set_motors(True)
        self._armed_t_s = self.t_s
        self._took_off = not self.vehicle.on_ground
        s = self.vehicle.state()
        if self.vehicle.on_ground:
            self.home_ned_m = (s.north_m, s.east_m, s.down_m)
        self._hold_point = None
        return MavResult.ACCEPTED

    def _offboard_blocks_arming(self) -> bool:
        """PX4 refuses to arm in OFFBOARD without a fresh setpoint."""
        return self.mode is Px4Mode.OFFBOARD and not self.offboard_signal_ok()

    def disarm(self, force: bool = False) -> MavResult:
        """MAV_CMD_COMPONENT_ARM_DISARM with p1=0; refused in the air unless forced."""
        if not self.armed:
            return MavResult.ACCEPTED
        if self.in_air and not force:
            return MavResult.TEMPORARILY_REJECTED
        self._disarm()
        return MavResult.ACCEPTED

    def takeoff(self, altitude_rel_m: float | None = None) -> MavResult:
        """MAV_CMD_NAV_TAKEOFF; altitude above home, MIS_TAKEOFF_ALT when None."""
        if not self.armed:
            return MavResult.DENIED
        if self.in_air and self.landed_state is not LandedState.TAKEOFF:
            return MavResult.TEMPORARILY_REJECTED
        alt = self.params.get("MIS_TAKEOFF_ALT") if altitude_rel_m is None else altitude_rel_m
        if not (math.isfinite(alt) and alt > 0.0):
            return MavResult.DENIED
        s = self.vehicle.state()
        self._takeoff_point = (s.north_m, s.east_m, self.home_ned_m[2] - alt)
        self._hold_yaw_rad = s.yaw_rad
        self._offboard_failsafe = False
        if self.landed_state is not LandedState.TAKEOFF:
            self._takeoff_t_s = self.t_s
        self._set_mode(Px4Mode.TAKEOFF)
        self.landed_state = LandedState.TAKEOFF
        return MavResult.ACCEPTED

    def land(self) -> MavResult:
        """MAV_CMD_NAV_LAND at the current position."""
        if not self.armed:
            return MavResult.DENIED
        self._offboard_failsafe = False
        self._set_mode(Px4Mode.LAND)
        return MavResult.ACCEPTED

    def set_mode(self, mode: Px4Mode) -> MavResult:
        """MAV_CMD_DO_SET_MODE (commanded by a client: clears the offboard failsafe)."""
        if mode is Px4Mode.OFFBOARD and not self.offboard_signal_ok():
            return MavResult.TEMPORARILY_REJECTED
        if mode.needs_manual_control and not self.config.rc_present:
            return MavResult.TEMPORARILY_REJECTED
        if mode is Px4Mode.MISSION:
            return MavResult.TEMPORARILY_REJECTED  # no mission loaded
        if mode is Px4Mode.TAKEOFF:
            return self.takeoff()
        self._offboard_failsafe = False
        self._set_mode(mode)
        return MavResult.ACCEPTED

    def on_setpoint(self, setpoint: OffboardSetpoint) -> None:
        """An offboard setpoint arrived; resuming setpoints end an offboard failsafe."""
        self._setpoint = setpoint
        self._setpoint_t_s = self.t_s
        if self._offboard_failsafe and self.armed:
            self._offboard_failsafe = False
            self._set_mode(Px4Mode.OFFBOARD)

    # -- stepping -------------------------------------------------------------------------

    def step(self, dt_s: float) -> None:
        """Advance the commander and the vehicle by ``dt_s`` of simulated time."""
        if self.armed:
            self._check_failsafe()
            self.vehicle.set_target(self._control_target())
        self.vehicle.step(dt_s)
        s = self.vehicle.state()
        self._update_landed_state(s)
        self._auto_disarm()
        self.battery.step(
            dt_s, self.armed, self.in_air, math.hypot(s.vel_north_m_s, s.vel_east_m_s)
        )
        drain_s = self.params.get("SIM_BAT_DRAIN")
        if drain_s > 0 and self.armed:
            self.battery.drain(dt_s, drain_s, self.params.get("SIM_BAT_MIN_PCT") / 100.0)
        if self.armed and self.in_air:
            self._check_battery()
        if len(self.mode_log) > 64:
            del self.mode_log[:-32]

    def _check_battery(self) -> None:
        """PX4's low-battery failsafe (COM_LOW_BAT_ACT): 0 warns only; 1 returns at
        BAT_CRIT_THR; 2 lands at BAT_EMERGEN_THR; 3 returns at critical, lands at emergency.
        Entered once per level, from any mode; a pilot may take over again after it."""
        remaining = self.battery.state().remaining_frac
        action = self.params.get_int("COM_LOW_BAT_ACT")
        level = (
            "emergency" if remaining <= self.params.get("BAT_EMERGEN_THR")
            else "critical" if remaining <= self.params.get("BAT_CRIT_THR")
            else "low" if remaining <= self.params.get("BAT_LOW_THR")
            else "ok"
        )  # fmt: skip
        if level == self._battery_level:
            return
        self._battery_level = level
        target = None
        if level == "critical" and action in (1, 3):
            target = Px4Mode.RTL
        elif level == "emergency" and action in (2, 3):
            target = Px4Mode.LAND
        if target is not None and self.mode is not target:
            self._set_mode(target)
            self.battery_failsafes += 1

    def _check_failsafe(self) -> None:
        if self.t_s < self._next_failsafe_check_s:
            return
        self._next_failsafe_check_s = self.t_s + 1.0 / self.config.failsafe_check_hz
        if self.mode is not Px4Mode.OFFBOARD or self.offboard_signal_ok():
            return
        action = self.params.get_int("COM_OBL_RC_ACT")
        if action in (6, 7):  # terminate, disarm
            self._disarm()
            return
        target = {
            0: Px4Mode.POSCTL,
            1: Px4Mode.ALTCTL,
            2: Px4Mode.STABILIZED,
            3: Px4Mode.RTL,
            4: Px4Mode.LAND,
            5: Px4Mode.HOLD,
        }.get(action, Px4Mode.RTL)
        if target.needs_manual_control and not self.config.rc_present:
            target = Px4Mode.RTL
        self._set_mode(target)
        self._offboard_failsafe = True

    def _control_target(self) -> ControlTarget:
        s = self.vehicle.state()
        mode = self.mode
        if mode is Px4Mode.TAKEOFF:
            n, e, d = self._takeoff_point
            return ControlTarget(
                hold_north_m=n,
                hold_east_m=e,
                hold_down_m=d,
                yaw_rad=self._hold_yaw_rad,
                max_climb_m_s=self._takeoff_climb_m_s(),
            )
        if mode is Px4Mode.OFFBOARD and self._setpoint is not None:
            return self._offboard_target(self._setpoint, s)
        if not self._took_off or self.landed_state is LandedState.ON_GROUND:
            return ControlTarget()  # armed on the ground: idle
        if mode is Px4Mode.LAND:
            n, e, _ = self._entry_point
            return ControlTarget(
                hold_north_m=n,
                hold_east_m=e,
                vel_down_m_s=self._land_speed(s),
                yaw_rad=self._hold_yaw_rad,
            )
        if mode is Px4Mode.RTL:
            return self._rtl_target(s)
        return self._hold_target(s)

    def _hold_target(self, s: MulticopterState) -> ControlTarget:
        """Brake, then hold the point where the vehicle stopped."""
        hold = self._capture_hold(s)
        if hold is None:  # still braking
            return ControlTarget(yaw_rad=self._hold_yaw_rad, hold_down_m=self._entry_point[2])
        return ControlTarget(
            hold_north_m=hold[0],
            hold_east_m=hold[1],
            hold_down_m=hold[2],
            yaw_rad=self._hold_yaw_rad,
        )

    def _offboard_target(self, sp: OffboardSetpoint, s: MulticopterState) -> ControlTarget:
        yaw_rad = sp.yaw_rad
        yaw_rate = sp.yaw_rate_rad_s
        if yaw_rad is None and yaw_rate is None:
            yaw_rad = self._hold_yaw_rad
        if sp.north_m is not None and sp.east_m is not None:
            return ControlTarget(
                hold_north_m=sp.north_m,
                hold_east_m=sp.east_m,
                hold_down_m=sp.down_m if sp.down_m is not None else s.down_m,
                yaw_rad=yaw_rad,
                yaw_rate_rad_s=yaw_rate or 0.0,
            )
        return ControlTarget(
            vel_north_m_s=sp.vel_north_m_s,
            vel_east_m_s=sp.vel_east_m_s,
            vel_down_m_s=sp.vel_down_m_s,
            yaw_rad=yaw_rad,
            yaw_rate_rad_s=yaw_rate or 0.0,
            offboard_velocity=True,
            max_speed_xy_m_s=self._velocity_cap_m_s(),
        )

    def _velocity_cap_m_s(self) -> float | None:
        """The fastest horizontal velocity setpoint flown (MPC_XY_VEL_MAX)."""
        return self.params.get("MPC_XY_VEL_MAX")

    def _rtl_target(self, s: MulticopterState) -> ControlTarget:
        home_n, home_e, _ = self.home_ned_m
        dist = math.hypot(home_n - s.north_m, home_e - s.east_m)
        if self._rtl_phase == "climb":
            if s.down_m <= self._rtl_down_m + 0.5 or dist < 1.0:
                self._rtl_phase = "return"
            else:
                return ControlTarget(
                    hold_north_m=self._entry_point[0],
                    hold_east_m=self._entry_point[1],
                    hold_down_m=self._rtl_down_m,
                    yaw_rad=self._hold_yaw_rad,
                )
        if self._rtl_phase == "return":
            if dist < 0.5:
                self._rtl_phase = "land"
                self._hold_yaw_rad = s.yaw_rad
            else:
                return ControlTarget(
                    hold_north_m=home_n,
                    hold_east_m=home_e,
                    hold_down_m=self._rtl_down_m,
                    max_speed_xy_m_s=self._rtl_speed_m_s(),
                    yaw_rad=math.atan2(home_e - s.east_m, home_n - s.north_m)
                    if dist > 2.0
                    else s.yaw_rad,
                )
        return ControlTarget(
            hold_north_m=home_n,
            hold_east_m=home_e,
            vel_down_m_s=self._land_speed(s),
            yaw_rad=self._hold_yaw_rad,
        )

    def _rtl_speed_m_s(self) -> float:
        """Horizontal speed of a return (MPC_XY_CRUISE)."""
        return self.params.get("MPC_XY_CRUISE")

    def _rtl_return_alt_m(self) -> float:
        """Height above home a return climbs to (RTL_RETURN_ALT)."""
        return self.params.get("RTL_RETURN_ALT")

    def _takeoff_complete(self) -> None:
        """At the top of a take-off: Hold at the take-off point, as PX4 does."""
        self._set_mode(Px4Mode.HOLD)
        self._hold_point = self._takeoff_point

    def _takeoff_climb_m_s(self) -> float:
        """MPC_TKO_SPEED, ramped up over MPC_TKO_RAMP_T as PX4's takeoff does."""
        speed = self.params.get("MPC_TKO_SPEED")
        ramp_s = self.params.get("MPC_TKO_RAMP_T")
        if ramp_s <= 0.0:
            return speed
        return speed * min(1.0, max(0.05, (self.t_s - self._takeoff_t_s) / ramp_s))

    def _land_speed(self, s: MulticopterState) -> float:
        slow = self.params.get("MPC_LAND_SPEED")
        fast = max(slow, self.params.get("MPC_Z_VEL_MAX_DN"))
        height = self.home_ned_m[2] - s.down_m
        if height <= _LAND_SLOW_HEIGHT_M:
            return slow
        if height >= _LAND_FAST_HEIGHT_M:
            return fast
        frac = (height - _LAND_SLOW_HEIGHT_M) / (_LAND_FAST_HEIGHT_M - _LAND_SLOW_HEIGHT_M)
        return slow + frac * (fast - slow)

    def _capture_hold(self, s: MulticopterState) -> tuple[float, float, float] | None:
        """The hold point, captured once the vehicle has braked."""
        if self._hold_point is None:
            if math.hypot(s.vel_north_m_s, s.vel_east_m_s) > _HOLD_CAPTURE_SPEED_M_S:
                return None
            self._hold_point = (s.north_m, s.east_m, s.down_m)
            self._hold_yaw_rad = s.yaw_rad
        return self._hold_point

    # -- internals ------------------------------------------------------------------------

    def _set_mode(self, mode: Px4Mode) -> None:
        self.mode = mode
        if self.wire_mode is not self.mode_log[-1][1]:
            self.mode_log.append((self.t_s, self.wire_mode))
        s = self.vehicle.state()
        self._hold_point = None
        self._hold_yaw_rad = s.yaw_rad
        self._entry_point = (s.north_m, s.east_m, s.down_m)
        if mode is Px4Mode.RTL:
            self._rtl_phase = "climb"
            self._rtl_down_m = min(s.down_m, self.home_ned_m[2] - self._rtl_return_alt_m())

    def _disarm(self) -> None:
        self.armed = False
        self.vehicle.set_motors(False)
        self._offboard_failsafe = False

    def _update_landed_state(self, s: MulticopterState) -> None:
        height = self.home_ned_m[2] - s.down_m
        if self.vehicle.on_ground:
            if self._on_ground_since_s is None:
                self._on_ground_since_s = s.t_s
        else:
            self._on_ground_since_s = None
        if self.landed_state is LandedState.ON_GROUND:
            if self.armed and height > _IN_AIR_HEIGHT_M:
                self.landed_state = LandedState.IN_AIR
                self._took_off = True
            return
        if self.landed_state is LandedState.TAKEOFF:
            self._took_off = self._took_off or height > _IN_AIR_HEIGHT_M
            if self.mode is not Px4Mode.TAKEOFF:  # another mode took over mid-climb
                airborne = self._took_off and not self.vehicle.on_ground
                self.landed_state = LandedState.IN_AIR if airborne else LandedState.ON_GROUND
                return
            if (
                abs(s.down_m - self._takeoff_point[2]) < _TAKEOFF_REACHED_M
                and abs(s.vel_down_m_s) < 0.2
            ):
                self.landed_state = LandedState.IN_AIR
                self._takeoff_complete()
            return
        landing = self.mode is Px4Mode.LAND or (
            self.mode is Px4Mode.RTL and self._rtl_phase == "land"
        )
        if landing or not self.armed:
            self.landed_state = LandedState.LANDING if self.armed else self.landed_state
            grounded_for = (
                0.0 if self._on_ground_since_s is None else s.t_s - self._on_ground_since_s
            )
            if grounded_for >= self.config.land_detect_s or (
                not self.armed and self._on_ground_since_s is not None
            ):
                self.landed_state = LandedState.ON_GROUND
                self._landed_since_s = s.t_s
        elif self.landed_state is LandedState.LANDING:
            self.landed_state = LandedState.IN_AIR

    def _auto_disarm(self) -> None:
        if not self.armed or self.landed_state is not LandedState.ON_GROUND:
            return
        now = self.t_s
        if self._took_off:
            limit = self.params.get("COM_DISARM_LAND")
            since = self._landed_since_s if self._landed_since_s is not None else now
        else:
            limit = self.params.get("COM_DISARM_PRFLT")
            since = self._armed_t_s
        if limit > 0.0 and now - since >= limit:
            self._disarm()
