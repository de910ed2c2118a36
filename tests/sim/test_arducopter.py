"""Unit tests of the sim autopilot's ArduCopter personality (no threads, no network)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from follow.core.types import FlightMode
from sim.autopilot import AutopilotConfig, LandedState, MavResult, OffboardSetpoint, ParamStore
from sim.autopilot.ardupilot import ARDUCOPTER_PARAMS, ArduCopterCommander, CopterMode
from sim.autopilot.telemetry import Snapshot, build_message
from sim.dynamics import Multicopter

DT_S = 0.01


def _copter(rc: bool = False, **params: float) -> ArduCopterCommander:
    cfg = AutopilotConfig(boot_health_delay_s=0.0, autopilot="ardupilot", rc_present=rc)
    return ArduCopterCommander(Multicopter(seed=3), ParamStore(params, ARDUCOPTER_PARAMS), cfg)


def _run(c: ArduCopterCommander, seconds: float, sp: OffboardSetpoint | None = None) -> None:
    for i in range(round(seconds / DT_S)):
        if sp is not None and i % 5 == 0:
            c.on_setpoint(sp)
        c.step(DT_S)


def _height_m(c: ArduCopterCommander) -> float:
    return c.home_ned_m[2] - c.vehicle.state().down_m


def _airborne_in_guided(c: ArduCopterCommander, alt_m: float = 5.0) -> None:
    assert c.set_copter_mode(CopterMode.GUIDED) is MavResult.ACCEPTED
    assert c.arm() is MavResult.ACCEPTED
    assert c.takeoff(alt_m) is MavResult.ACCEPTED
    _run(c, 6.0)
    assert c.landed_state is LandedState.IN_AIR


def test_modes_read_as_mavsdk_reports_them() -> None:
    assert CopterMode.GUIDED.flight_mode is FlightMode.OFFBOARD
    assert CopterMode.BRAKE.flight_mode is FlightMode.HOLD
    assert CopterMode.LOITER.flight_mode is FlightMode.HOLD
    assert CopterMode.RTL.flight_mode is FlightMode.RETURN_TO_LAUNCH
    assert CopterMode.SMART_RTL.flight_mode is FlightMode.UNKNOWN
    assert CopterMode.GUIDED.custom_mode == 4 and CopterMode.BRAKE.custom_mode == 17


def test_takeoff_only_in_guided_and_it_stays_guided_at_the_top() -> None:
    c = _copter()
    assert c.arm() is MavResult.ACCEPTED  # in STABILIZE on the ground
    assert c.takeoff(5.0) is MavResult.FAILED  # not GUIDED
    assert c.set_copter_mode(CopterMode.GUIDED) is MavResult.ACCEPTED
    assert c.takeoff(None) is MavResult.FAILED  # no altitude
    assert c.takeoff(5.0) is MavResult.ACCEPTED
    _run(c, 6.0)
    assert c.copter_mode is CopterMode.GUIDED and c.wire_mode is CopterMode.GUIDED
    assert c.landed_state is LandedState.IN_AIR
    assert abs(_height_m(c) - 5.0) < 0.2
    _run(c, 3.0)  # no target: it holds the take-off point
    assert abs(_height_m(c) - 5.0) < 0.2


def test_velocity_target_acts_in_guided_and_times_out_after_guid_timeout() -> None:
    c = _copter(GUID_TIMEOUT=1.0)
    _airborne_in_guided(c)
    c.on_setpoint(OffboardSetpoint(vel_north_m_s=3.0))
    _run(c, 0.9)  # one target, not renewed
    assert c.vehicle.state().vel_north_m_s > 1.0
    _run(c, 3.0)  # past GUID_TIMEOUT: stopped, still GUIDED, armed, in the air
    s = c.vehicle.state()
    assert abs(s.vel_north_m_s) < 0.3, s
    assert c.copter_mode is CopterMode.GUIDED and c.armed and c.in_air


def test_targets_outside_guided_are_ignored_and_no_offboard_failsafe() -> None:
    c = _copter()
    _airborne_in_guided(c)
    assert c.set_copter_mode(CopterMode.BRAKE) is MavResult.ACCEPTED
    _run(c, 2.0, OffboardSetpoint(vel_north_m_s=4.0))
    assert abs(c.vehicle.state().vel_north_m_s) < 0.3
    assert c.copter_mode is CopterMode.BRAKE
    assert c.set_copter_mode(CopterMode.GUIDED) is MavResult.ACCEPTED
    _run(c, 1.0, OffboardSetpoint(vel_north_m_s=2.0))
    _run(c, 5.0)  # the companion went quiet: no mode change (PX4 would fail safe)
    assert c.copter_mode is CopterMode.GUIDED


def test_arming_is_refused_in_modes_that_cannot_arm() -> None:
    c = _copter()
    assert c.set_copter_mode(CopterMode.RTL) is MavResult.ACCEPTED
    assert c.arm() is MavResult.FAILED
    assert c.set_copter_mode(CopterMode.BRAKE) is MavResult.ACCEPTED
    assert c.arm() is MavResult.FAILED
    assert c.set_copter_mode(CopterMode.GUIDED) is MavResult.ACCEPTED
    assert c.arm() is MavResult.ACCEPTED


def test_pilot_modes_need_rc_and_auto_needs_a_mission() -> None:
    assert _copter().set_copter_mode(CopterMode.STABILIZE) is MavResult.FAILED
    assert _copter(rc=True).set_copter_mode(CopterMode.LOITER) is MavResult.ACCEPTED
    assert _copter(rc=True).set_copter_mode(CopterMode.AUTO) is MavResult.FAILED


def test_disarms_after_disarm_delay_when_armed_on_the_ground() -> None:
    c = _copter(DISARM_DELAY=2)
    assert c.set_copter_mode(CopterMode.GUIDED) is MavResult.ACCEPTED
    assert c.arm() is MavResult.ACCEPTED
    _run(c, 1.5)
    assert c.armed
    _run(c, 1.0)
    assert not c.armed


def test_land_then_battery_failsafe_by_remaining_capacity() -> None:
    c = _copter(BATT_LOW_MAH=4000.0, BATT_FS_LOW_ACT=2, SIM_BAT_DRAIN=100.0)
    _airborne_in_guided(c)  # the drain takes the pack below 4000 mAh within seconds
    _run(c, 20.0)
    assert c.copter_mode is CopterMode.RTL and c.battery_failsafes == 1
    c2 = _copter()
    _airborne_in_guided(c2, alt_m=3.0)
    assert c2.land() is MavResult.ACCEPTED
    _run(c2, 12.0)
    assert c2.copter_mode is CopterMode.LAND and c2.landed_state is LandedState.ON_GROUND


def test_telemetry_speaks_as_arducopter() -> None:
    c = _copter()
    s = c.vehicle.state()
    snap = Snapshot(
        state=s, reported_mode=c.reported_mode(), armed=False,
        landed_state=c.landed_state, health_ok=True, home_ned_m=c.home_ned_m,
        battery=c.battery_state(), battery_cells=4, origin_lat_deg=47.0, origin_lon_deg=8.0,
        origin_alt_amsl_m=400.0, autopilot="ardupilot",
    )  # fmt: skip
    hb = build_message("HEARTBEAT", snap)
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA  # type: ignore[attr-defined]
    assert hb.custom_mode == CopterMode.STABILIZE.custom_mode  # type: ignore[attr-defined]
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # type: ignore[attr-defined]
    status = build_message("SYS_STATUS", snap)
    assert status.onboard_control_sensors_health & 0x10000000  # type: ignore[attr-defined]
    ekf = build_message("EKF_STATUS_REPORT", snap)
    assert ekf is not None and ekf.flags & 16  # type: ignore[attr-defined]
    unhealthy = build_message("SYS_STATUS", Snapshot(**{**snap.__dict__, "health_ok": False}))
    assert not unhealthy.onboard_control_sensors_health & 0x10000000  # type: ignore[attr-defined]
