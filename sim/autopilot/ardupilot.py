"""The ArduCopter personality of the sim autopilot: modes, parameters, streams, commander.

The physics, landed-state logic and position holds are the PX4 commander's; what differs
is what ArduCopter (4.6) does differently on MAVLink and in the modes a companion uses:

- custom modes are ArduCopter's numbers (GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17 ...);
- take-off is MAV_CMD_NAV_TAKEOFF in GUIDED (param 7: metres above home), and the copter
  stays in GUIDED at the top, holding position;
- velocity targets (SET_POSITION_TARGET_LOCAL_NED) act only in GUIDED; a velocity target
  not renewed within GUID_TIMEOUT (3 s) is zeroed, the copter stops and stays in GUIDED;
- there is no offboard-loss failsafe: nothing like PX4's COM_OF_LOSS_T;
- arming refuses the modes that cannot arm (RTL, LAND, AUTO, BRAKE), and a copter armed
  on the ground disarms after DISARM_DELAY;
- the battery failsafe is BATT_FS_LOW_ACT / BATT_FS_CRT_ACT at BATT_LOW_MAH / BATT_CRT_MAH
  (remaining capacity) or BATT_LOW_VOLT / BATT_CRT_VOLT;
- nothing but HEARTBEAT is streamed until a ground station asks (SRx_ rates default to 0
  on Copter), by SET_MESSAGE_INTERVAL or by REQUEST_DATA_STREAM.
"""

from __future__ import annotations

import math
from enum import IntEnum

from follow.core import FlightMode
from sim.autopilot.commander import Commander, MavResult, OffboardSetpoint
from sim.autopilot.config import ARDUCOPTER_STREAM_RATES_HZ, AutopilotConfig
from sim.autopilot.modes import LandedState, Px4Mode
from sim.autopilot.params import ParamSpec, ParamStore
from sim.dynamics import ControlTarget, Multicopter, MulticopterState

__all__ = [
    "ARDUCOPTER_PARAMS",
    "ARDUCOPTER_STREAM_RATES_HZ",
    "DATA_STREAM_GROUPS",
    "ArduCopterCommander",
    "CopterMode",
]


class CopterMode(IntEnum):
    """ArduCopter flight modes (HEARTBEAT ``custom_mode``)."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    CIRCLE = 7
    LAND = 9
    DRIFT = 11
    SPORT = 13
    POSHOLD = 16
    BRAKE = 17
    SMART_RTL = 21

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT ``custom_mode`` field."""
        return int(self.value)

    @property
    def flight_mode(self) -> FlightMode:
        """What MAVSDK reports for this mode (GUIDED reads as OFFBOARD, BRAKE as HOLD)."""
        return _FLIGHT_MODES.get(self, FlightMode.UNKNOWN)

    @property
    def needs_manual_control(self) -> bool:
        """Modes flown from the sticks (refused without an RC link)."""
        return self in _PILOT_MODES

    @property
    def allows_arming(self) -> bool:
        """ArduCopter arms in the pilot modes, LOITER and GUIDED, not in RTL, LAND, AUTO, BRAKE."""
        return self not in (CopterMode.RTL, CopterMode.LAND, CopterMode.AUTO, CopterMode.BRAKE,
                            CopterMode.SMART_RTL)  # fmt: skip

    @property
    def behaviour(self) -> Px4Mode:
        """The commander behaviour that flies this mode in the sim."""
        return _BEHAVIOUR[self]


_PILOT_MODES = frozenset(
    {CopterMode.STABILIZE, CopterMode.ACRO, CopterMode.ALT_HOLD, CopterMode.DRIFT,
     CopterMode.SPORT, CopterMode.POSHOLD, CopterMode.LOITER, CopterMode.CIRCLE}
)  # fmt: skip
# LOITER and POSHOLD hold position with sticks centred but need a throttle stick: with no RC
# (the sim's default) ArduCopter would descend in them, so the sim refuses them like PX4's
# Position mode. A pilot's takeover (RC present) may use them.

_FLIGHT_MODES = {
    CopterMode.STABILIZE: FlightMode.STABILIZED,
    CopterMode.ACRO: FlightMode.ACRO,
    CopterMode.ALT_HOLD: FlightMode.ALTCTL,
    CopterMode.AUTO: FlightMode.MISSION,
    CopterMode.GUIDED: FlightMode.OFFBOARD,
    CopterMode.LOITER: FlightMode.HOLD,
    CopterMode.RTL: FlightMode.RETURN_TO_LAUNCH,
    CopterMode.LAND: FlightMode.LAND,
    CopterMode.POSHOLD: FlightMode.POSCTL,
    CopterMode.BRAKE: FlightMode.HOLD,
}

_BEHAVIOUR = {
    CopterMode.STABILIZE: Px4Mode.STABILIZED,
    CopterMode.ACRO: Px4Mode.ACRO,
    CopterMode.ALT_HOLD: Px4Mode.ALTCTL,
    CopterMode.AUTO: Px4Mode.MISSION,
    CopterMode.GUIDED: Px4Mode.OFFBOARD,
    CopterMode.LOITER: Px4Mode.POSCTL,
    CopterMode.RTL: Px4Mode.RTL,
    CopterMode.CIRCLE: Px4Mode.POSCTL,
    CopterMode.LAND: Px4Mode.LAND,
    CopterMode.DRIFT: Px4Mode.POSCTL,
    CopterMode.SPORT: Px4Mode.POSCTL,
    CopterMode.POSHOLD: Px4Mode.POSCTL,
    CopterMode.BRAKE: Px4Mode.HOLD,
    CopterMode.SMART_RTL: Px4Mode.RTL,
}

# ArduCopter's names for what the sim models (units as ArduPilot's: cm, cm/s, mAh, V, s).
ARDUCOPTER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("ARMING_CHECK", 1, is_int=True),
    ParamSpec("BATT_CAPACITY", 5000, is_int=True),
    ParamSpec("BATT_CRT_MAH", 0.0),
    ParamSpec("BATT_CRT_VOLT", 0.0),
    ParamSpec("BATT_FS_CRT_ACT", 0, is_int=True),  # 0 none, 1 land, 2 RTL, 3 SmartRTL/RTL
    ParamSpec("BATT_FS_LOW_ACT", 0, is_int=True),
    ParamSpec("BATT_LOW_MAH", 0.0),
    ParamSpec("BATT_LOW_VOLT", 10.5),
    ParamSpec("DISARM_DELAY", 10, is_int=True),
    ParamSpec("FS_GCS_ENABLE", 0, is_int=True),
    ParamSpec("FS_THR_ENABLE", 1, is_int=True),
    ParamSpec("GUID_TIMEOUT", 3.0),
    ParamSpec("LAND_SPEED", 50, is_int=True),
    ParamSpec("LAND_SPEED_HIGH", 0, is_int=True),
    ParamSpec("PILOT_TKOFF_ALT", 0.0),
    ParamSpec("RTL_ALT", 1500, is_int=True),
    ParamSpec("RTL_SPEED", 0, is_int=True),
    ParamSpec("SYSID_THISMAV", 1, is_int=True),
    ParamSpec("WPNAV_SPEED", 500.0),
    ParamSpec("WPNAV_SPEED_DN", 150.0),
    ParamSpec("WPNAV_SPEED_UP", 250.0),
    # The sim's own (as in the PX4 personality): drain, floor, NaN attitude.
    ParamSpec("SIM_ATT_NAN", 0, is_int=True),
    ParamSpec("SIM_BAT_DRAIN", 0.0),
    ParamSpec("SIM_BAT_MIN_PCT", 0.0),
)

# REQUEST_DATA_STREAM stream ids (MAV_DATA_STREAM) and the modelled messages in each of
# ArduPilot's groups (SRx_EXT_STAT, SRx_POSITION, SRx_EXTRA1, SRx_EXTRA3; 0 means all).
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    2: ("SYS_STATUS", "GPS_RAW_INT"),  # EXTENDED_STATUS
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),  # POSITION
    10: ("ATTITUDE",),  # EXTRA1
    12: ("BATTERY_STATUS", "EKF_STATUS_REPORT"),  # EXTRA3
}
DATA_STREAM_GROUPS[0] = tuple(name for group in DATA_STREAM_GROUPS.values() for name in group)


class ArduCopterCommander(Commander):
    """ArduCopter's mode logic over the sim's multicopter (see the module docstring)."""

    def __init__(self, vehicle: Multicopter, params: ParamStore, config: AutopilotConfig) -> None:
        super().__init__(vehicle, params, config)
        self.copter_mode = CopterMode.STABILIZE  # as ArduCopter boots (behaviour: idle)
        self.mode_log = [(self.t_s, self.copter_mode)]
        self._guided_takeoff = False

    @property
    def wire_mode(self) -> CopterMode:  # type: ignore[override]
        """The mode the heartbeat carries."""
        return self.copter_mode

    def offboard_signal_ok(self) -> bool:
        """A guided target newer than GUID_TIMEOUT."""
        return self.t_s - self._setpoint_t_s <= self.params.get("GUID_TIMEOUT")

    # -- commands -------------------------------------------------------------------------

    def arm(self, force: bool = False) -> MavResult:
        """ARM: refused in modes that cannot arm and, unless forced, before the checks pass."""
        if self.armed:
            return MavResult.ACCEPTED
        if not force and (not self.copter_mode.allows_arming or not self.health_ok):
            return MavResult.FAILED
        return super().arm(force=True)

    def _offboard_blocks_arming(self) -> bool:
        return False  # GUIDED arms without a target

    def takeoff(self, altitude_rel_m: float | None = None) -> MavResult:
        """NAV_TAKEOFF in GUIDED, armed and landed; climbs to ``altitude_rel_m`` above home."""
        if self.copter_mode is not CopterMode.GUIDED or not self.armed:
            return MavResult.FAILED
        if self.in_air and self.landed_state is not LandedState.TAKEOFF:
            return MavResult.FAILED
        if altitude_rel_m is None or not (math.isfinite(altitude_rel_m) and altitude_rel_m > 0):
            return MavResult.FAILED
        result = super().takeoff(altitude_rel_m)
        if result is MavResult.ACCEPTED:
            self._guided_takeoff = True
            self._setpoint = None
        return result

    def land(self) -> MavResult:
        """NAV_LAND: LAND mode where the copter is."""
        return self.set_copter_mode(CopterMode.LAND)

    def set_mode(self, mode: Px4Mode) -> MavResult:
        """PX4 modes mean nothing to ArduCopter (DO_SET_MODE carries copter modes)."""
        return MavResult.DENIED

    def set_copter_mode(self, mode: CopterMode) -> MavResult:
        """MAV_CMD_DO_SET_MODE with ``custom_mode`` = ``mode``."""
        if mode.needs_manual_control and not self.config.rc_present:
            return MavResult.FAILED
        if mode is CopterMode.AUTO:
            return MavResult.FAILED  # no mission loaded
        if mode is CopterMode.GUIDED and self.copter_mode is not CopterMode.GUIDED:
            self._setpoint = None  # GUIDED starts by holding where it is
        self._guided_takeoff = self._guided_takeoff and mode is CopterMode.GUIDED
        self.copter_mode = mode
        behaviour = mode.behaviour
        if self._guided_takeoff:
            behaviour = Px4Mode.TAKEOFF
        self._set_mode(behaviour)
        return MavResult.ACCEPTED

    def on_setpoint(self, setpoint: OffboardSetpoint) -> None:
        """A guided target: acted on only in GUIDED (ignored otherwise, as ArduCopter does);
        it ends a guided take-off."""
        if self.copter_mode is not CopterMode.GUIDED:
            return
        self._setpoint = setpoint
        self._setpoint_t_s = self.t_s
        if self._guided_takeoff:
            self._guided_takeoff = False
            self._set_mode(Px4Mode.OFFBOARD)

    # -- behaviour ------------------------------------------------------------------------

    def _check_failsafe(self) -> None:
        """No offboard-loss failsafe on ArduPilot (GUID_TIMEOUT only zeroes the velocity)."""

    def _control_target(self) -> ControlTarget:
        if self.mode is Px4Mode.OFFBOARD:
            sp = self._setpoint
            if sp is None or (sp.north_m is None and not self.offboard_signal_ok()):
                if not self._took_off or self.landed_state is LandedState.ON_GROUND:
                    return super()._control_target()
                return self._hold_target(self.vehicle.state())  # timed out: stop and hold
            self._hold_point = None
        return super()._control_target()

    def _takeoff_complete(self) -> None:
        """At the top of a guided take-off: stay in GUIDED, holding the take-off point."""
        self._guided_takeoff = False
        self._set_mode(Px4Mode.OFFBOARD)
        self._setpoint = None
        self._hold_point = self._takeoff_point

    def _battery_failsafe_mode(self, remaining_frac: float, voltage_v: float) -> CopterMode | None:
        """BATT_FS_LOW_ACT / BATT_FS_CRT_ACT at their mAh or voltage thresholds."""
        remaining_mah = remaining_frac * self.params.get("BATT_CAPACITY")

        def below(mah_param: str, volt_param: str) -> bool:
            mah, volt = self.params.get(mah_param), self.params.get(volt_param)
            return (mah > 0 and remaining_mah <= mah) or (volt > 0 and voltage_v <= volt)

        level = (
            "critical" if below("BATT_CRT_MAH", "BATT_CRT_VOLT")
            else "low" if below("BATT_LOW_MAH", "BATT_LOW_VOLT")
            else "ok"
        )  # fmt: skip
        if level == self._battery_level:
            return None
        self._battery_level = level
        if level == "ok":
            return None
        param = "BATT_FS_CRT_ACT" if level == "critical" else "BATT_FS_LOW_ACT"
        action = self.params.get_int(param)
        return {1: CopterMode.LAND, 2: CopterMode.RTL, 3: CopterMode.RTL, 4: CopterMode.RTL}.get(
            action
        )

    def _check_battery(self) -> None:
        b = self.battery.state()
        target = self._battery_failsafe_mode(b.remaining_frac, b.voltage_v)
        if target is not None and target is not self.copter_mode:
            self.set_copter_mode(target)
            self.battery_failsafes += 1

    def _auto_disarm(self) -> None:
        """DISARM_DELAY after landing, or after arming without taking off."""
        if not self.armed or self.landed_state is not LandedState.ON_GROUND:
            return
        limit = self.params.get("DISARM_DELAY")
        since = (
            self._landed_since_s
            if self._took_off and self._landed_since_s is not None
            else self._armed_t_s
        )
        if limit > 0.0 and self.t_s - since >= limit and not self._guided_takeoff:
            self._disarm()

    def _land_speed(self, s: MulticopterState) -> float:
        """LAND_SPEED below 10 m (LAND_ALT_LOW), LAND_SPEED_HIGH or WPNAV_SPEED_DN above."""
        slow = self.params.get("LAND_SPEED") / 100.0
        fast = (self.params.get("LAND_SPEED_HIGH") or self.params.get("WPNAV_SPEED_DN")) / 100.0
        height = self.home_ned_m[2] - s.down_m
        return slow if height <= 10.0 else max(slow, fast)

    def _rtl_return_alt_m(self) -> float:
        return self.params.get("RTL_ALT") / 100.0

    def _rtl_speed_m_s(self) -> float:
        return (self.params.get("RTL_SPEED") or self.params.get("WPNAV_SPEED")) / 100.0

    def _takeoff_climb_m_s(self) -> float:
        return self.params.get("WPNAV_SPEED_UP") / 100.0

    def _velocity_cap_m_s(self) -> float | None:
        """No autopilot cap on GUIDED velocity targets is modelled: the airframe's only."""
        return None
