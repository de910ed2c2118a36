"""Unit tests of the PX4-like commander, modes and parameters (no threads, no network)."""

from __future__ import annotations

import math

import pytest

from sim.autopilot import (
    AutopilotConfig,
    Commander,
    LandedState,
    MavResult,
    OffboardSetpoint,
    ParamError,
    ParamStore,
    Px4Mode,
)
from sim.autopilot.params import (
    MAV_PARAM_TYPE_INT32,
    decode_param_value,
    encode_param_value,
)
from sim.dynamics import Multicopter

DT_S = 0.01


def _commander(params: dict[str, float] | None = None, **config: object) -> Commander:
    base = {
        "MPC_TKO_SPEED": 3.0,
        "MPC_TKO_RAMP_T": 0.5,
        "MPC_LAND_SPEED": 1.5,
        "RTL_RETURN_ALT": 6.0,
    }
    cfg = AutopilotConfig(boot_health_delay_s=0.0, **config)  # type: ignore[arg-type]
    return Commander(Multicopter(seed=3), ParamStore(base | (params or {})), cfg)


def _run(c: Commander, seconds: float, setpoint: OffboardSetpoint | None = None) -> None:
    for i in range(round(seconds / DT_S)):
        if setpoint is not None and i % 5 == 0:  # 20 Hz, as MAVSDK resends
            c.on_setpoint(setpoint)
        c.step(DT_S)


def _in_offboard(c: Commander, setpoint: OffboardSetpoint | None = None) -> OffboardSetpoint:
    sp = setpoint or OffboardSetpoint(vel_north_m_s=1.0)
    assert c.arm() is MavResult.ACCEPTED
    assert c.takeoff() is MavResult.ACCEPTED
    _run(c, 5.0)
    assert c.mode is Px4Mode.HOLD and c.landed_state is LandedState.IN_AIR
    c.on_setpoint(sp)
    assert c.set_mode(Px4Mode.OFFBOARD) is MavResult.ACCEPTED
    _run(c, 1.0, sp)
    return sp


def test_custom_mode_encoding_matches_px4() -> None:
    assert Px4Mode.READY.custom_mode == 17039360
    assert Px4Mode.TAKEOFF.custom_mode == 33816576
    assert Px4Mode.HOLD.custom_mode == 50593792
    assert Px4Mode.RTL.custom_mode == 84148224
    assert Px4Mode.LAND.custom_mode == 100925440
    assert Px4Mode.OFFBOARD.custom_mode == 393216
    assert Px4Mode.POSCTL.custom_mode == 196608
    assert Px4Mode.ALTCTL.custom_mode == 131072
    assert Px4Mode.STABILIZED.custom_mode == 458752
    assert Px4Mode.from_main_sub(4, 3) is Px4Mode.HOLD
    assert Px4Mode.from_main_sub(6, 0) is Px4Mode.OFFBOARD
    assert Px4Mode.from_main_sub(9, 0) is None


def test_integer_parameters_are_encoded_bytewise() -> None:
    raw = encode_param_value(5, is_int=True)
    assert raw != 5.0 and decode_param_value(raw, MAV_PARAM_TYPE_INT32) == 5
    store = ParamStore({"COM_OBL_RC_ACT": 4.4})
    assert store.get_int("COM_OBL_RC_ACT") == 4
    with pytest.raises(ParamError, match="NO_SUCH"):
        store.get("NO_SUCH")
    with pytest.raises(ParamError, match="finite"):
        store.set("MIS_TAKEOFF_ALT", math.nan)


def test_offboard_needs_a_fresh_setpoint() -> None:
    c = _commander()
    assert c.set_mode(Px4Mode.OFFBOARD) is MavResult.TEMPORARILY_REJECTED
    c.on_setpoint(OffboardSetpoint())
    assert c.set_mode(Px4Mode.OFFBOARD) is MavResult.ACCEPTED


def test_manual_modes_are_rejected_without_rc() -> None:
    c = _commander()
    assert c.set_mode(Px4Mode.POSCTL) is MavResult.TEMPORARILY_REJECTED
    assert _commander(rc_present=True).set_mode(Px4Mode.POSCTL) is MavResult.ACCEPTED


def test_arming_waits_for_health_and_disarm_is_refused_in_the_air() -> None:
    c = Commander(Multicopter(), ParamStore(), AutopilotConfig(boot_health_delay_s=1.0))
    assert c.arm() is MavResult.DENIED
    _run(c, 1.0)
    assert c.arm() is MavResult.ACCEPTED
    assert c.takeoff() is MavResult.ACCEPTED
    _run(c, 3.0)
    assert c.in_air
    assert c.disarm() is MavResult.TEMPORARILY_REJECTED
    assert c.disarm(force=True) is MavResult.ACCEPTED


@pytest.mark.parametrize(
    ("action", "rc_present", "expected"),
    [
        (0, False, Px4Mode.RTL),  # Position needs RC: falls through to Return
        (1, False, Px4Mode.RTL),
        (2, False, Px4Mode.RTL),
        (0, True, Px4Mode.POSCTL),
        (3, False, Px4Mode.RTL),
        (4, False, Px4Mode.LAND),
        (5, False, Px4Mode.HOLD),
    ],
)
def test_offboard_loss_switches_to_the_configured_mode(
    action: int, rc_present: bool, expected: Px4Mode
) -> None:
    c = _commander({"COM_OBL_RC_ACT": action, "COM_OF_LOSS_T": 0.5}, rc_present=rc_present)
    _in_offboard(c)
    t_last = c.t_s
    while c.mode is Px4Mode.OFFBOARD and c.t_s - t_last < 2.0:
        c.step(DT_S)
    assert c.mode is expected
    assert 0.5 <= c.t_s - t_last <= 0.5 + 0.1 + 2 * DT_S  # checked at 10 Hz


def test_offboard_loss_with_disarm_action_drops_the_vehicle() -> None:
    c = _commander({"COM_OBL_RC_ACT": 7})
    _in_offboard(c)
    _run(c, 1.5)
    assert not c.armed
    _run(c, 3.0)
    assert c.vehicle.on_ground and c.landed_state is LandedState.ON_GROUND


def test_resumed_setpoints_return_to_offboard_unless_a_mode_was_commanded() -> None:
    c = _commander({"COM_OBL_RC_ACT": 5})
    sp = _in_offboard(c)
    _run(c, 1.5)
    assert c.mode is Px4Mode.HOLD
    _run(c, 0.1, sp)
    assert c.mode is Px4Mode.OFFBOARD
    _run(c, 1.5)
    assert c.mode is Px4Mode.HOLD
    assert c.set_mode(Px4Mode.HOLD) is MavResult.ACCEPTED  # the pilot takes over
    _run(c, 0.1, sp)
    assert c.mode is Px4Mode.HOLD
    assert c.set_mode(Px4Mode.OFFBOARD) is MavResult.ACCEPTED
    _run(c, 1.5)
    assert c.mode is Px4Mode.HOLD  # lost again
    assert c.land() is MavResult.ACCEPTED  # so is a land command
    _run(c, 0.1, sp)
    assert c.mode is Px4Mode.LAND


def test_mode_is_reported_late() -> None:
    c = _commander(mode_report_delay_s=0.5)
    c.on_setpoint(OffboardSetpoint())
    c.set_mode(Px4Mode.OFFBOARD)
    assert c.reported_mode() is Px4Mode.HOLD
    _run(c, 0.45, OffboardSetpoint())
    assert c.reported_mode() is Px4Mode.HOLD
    _run(c, 0.1, OffboardSetpoint())
    assert c.reported_mode() is Px4Mode.OFFBOARD


def test_return_flies_home_and_lands_then_disarms() -> None:
    c = _commander({"COM_OBL_RC_ACT": 3})
    _in_offboard(c, OffboardSetpoint(vel_north_m_s=4.0, vel_east_m_s=3.0))
    _run(c, 4.0, OffboardSetpoint(vel_north_m_s=4.0, vel_east_m_s=3.0))
    assert math.hypot(c.vehicle.state().north_m, c.vehicle.state().east_m) > 10.0
    _run(c, 1.2)
    assert c.mode is Px4Mode.RTL
    max_height = 0.0
    for _ in range(int(60.0 / DT_S)):
        c.step(DT_S)
        max_height = max(max_height, c.vehicle.state().height_m)
        if not c.armed:
            break
    s = c.vehicle.state()
    assert not c.armed and c.landed_state is LandedState.ON_GROUND
    assert math.hypot(s.north_m, s.east_m) < 0.6
    assert max_height >= 6.0 - 0.3  # climbed to RTL_RETURN_ALT first


def test_auto_disarm_after_landing_and_when_never_taking_off() -> None:
    c = _commander({"COM_DISARM_PRFLT": 3.0})
    c.arm()
    _run(c, 2.9)
    assert c.armed
    _run(c, 0.2)
    assert not c.armed
    c = _commander({"COM_DISARM_LAND": 2.0})
    c.arm()
    c.takeoff()
    _run(c, 3.0)
    c.land()
    landed_at = None
    for _ in range(int(20.0 / DT_S)):
        c.step(DT_S)
        if landed_at is None and c.landed_state is LandedState.ON_GROUND:
            landed_at = c.t_s
        if not c.armed:
            break
    assert landed_at is not None
    assert c.t_s - landed_at == pytest.approx(2.0, abs=0.05)


def test_battery_drains_faster_in_flight() -> None:
    c = _commander()
    _run(c, 10.0)
    idle = 1.0 - c.battery_state().remaining_frac
    c.arm()
    c.takeoff()
    _run(c, 10.0)
    flying = 1.0 - c.battery_state().remaining_frac - idle
    assert flying > 10 * idle > 0.0
    assert c.battery_state().voltage_v < 16.8


def test_offboard_during_the_takeoff_climb_keeps_offboard() -> None:
    c = _commander()
    c.arm()
    c.takeoff()
    _run(c, 1.0)
    assert c.landed_state is LandedState.TAKEOFF
    sp = OffboardSetpoint(vel_down_m_s=-1.0)
    c.on_setpoint(sp)
    assert c.set_mode(Px4Mode.OFFBOARD) is MavResult.ACCEPTED
    _run(c, 5.0, sp)
    assert c.mode is Px4Mode.OFFBOARD and c.landed_state is LandedState.IN_AIR
    assert c.vehicle.state().height_m > 4.0
