"""Unit tests of how the flight link reads ArduCopter: modes and health."""

from __future__ import annotations

from follow.core.types import FlightMode
from follow.flight_link.ardupilot import ArduPilotHealth, flight_mode_from_copter
from follow.safety.mode_authority import ModeAuthority, ModeCommand

_SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x200000 | 0x10000000
_EKF_OK = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512


def _status(health: int, present: int = _SENSORS, enabled: int = _SENSORS) -> dict[str, int]:
    return {
        "onboard_control_sensors_present": present,
        "onboard_control_sensors_enabled": enabled,
        "onboard_control_sensors_health": health,
    }


def _healthy() -> ArduPilotHealth:
    h = ArduPilotHealth()
    h.on_message("SYS_STATUS", _status(_SENSORS))
    h.on_message("EKF_STATUS_REPORT", {"flags": _EKF_OK})
    h.on_message("GPS_RAW_INT", {"fix_type": 3})
    return h


def test_nothing_received_names_what_is_missing() -> None:
    h = ArduPilotHealth()
    assert not h.ok and h.missing() == ["SYS_STATUS (none received)"]
    h.on_message("SYS_STATUS", _status(_SENSORS))
    assert h.missing() == ["EKF_STATUS_REPORT (none received)", "GPS_RAW_INT (none received)"]


def test_healthy_copter_passes() -> None:
    assert _healthy().ok


def test_each_bad_report_is_named() -> None:
    h = _healthy()
    h.on_message("SYS_STATUS", _status(_SENSORS & ~0x10000000 & ~0x4))
    assert h.missing() == ["compass (SYS_STATUS)", "pre-arm checks (SYS_STATUS)"]
    h = _healthy()
    h.on_message("EKF_STATUS_REPORT", {"flags": 1 | 1024})
    assert "EKF absolute horizontal position" in h.missing()
    assert "EKF attitude" in h.missing()
    h = _healthy()
    h.on_message("GPS_RAW_INT", {"fix_type": 1})
    assert h.missing() == ["GPS 3D fix (fix type 1)"]


def test_a_compass_or_prearm_not_enabled_is_not_required() -> None:
    h = _healthy()
    without = _SENSORS & ~0x4 & ~0x10000000
    h.on_message("SYS_STATUS", _status(without, present=_SENSORS, enabled=without))
    assert h.ok, h.missing()


def test_armed_in_constant_position_mode_has_no_position() -> None:
    h = _healthy()
    h.on_message("HEARTBEAT", {"base_mode": 128 | 1, "custom_mode": 4})
    assert h.ok
    h.on_message("EKF_STATUS_REPORT", {"flags": _EKF_OK | 128})
    assert h.missing() == ["EKF absolute horizontal position"]


def test_modes_tell_loiter_from_brake() -> None:
    assert flight_mode_from_copter(4) is FlightMode.OFFBOARD
    assert flight_mode_from_copter(17) is FlightMode.HOLD
    assert flight_mode_from_copter(5) is FlightMode.LOITER
    assert flight_mode_from_copter(99) is FlightMode.UNKNOWN


def test_mode_authority_on_ardupilot_keeps_guided_after_takeoff_and_yields_to_loiter() -> None:
    px4 = ModeAuthority()
    px4.grant(ModeCommand.TAKEOFF, FlightMode.STABILIZED)
    assert px4.observe(FlightMode.OFFBOARD)  # PX4: offboard after take-off is not ours
    ap = ModeAuthority()
    ap.use_ardupilot()
    ap.grant(ModeCommand.TAKEOFF, FlightMode.STABILIZED)
    assert not ap.observe(FlightMode.OFFBOARD)  # GUIDED: the take-off's own mode
    assert ap.commanded(ModeCommand.HOLD, FlightMode.OFFBOARD)
    assert not ap.observe(FlightMode.HOLD)  # BRAKE
    assert ap.observe(FlightMode.LOITER)  # a pilot's LOITER: yield
    assert not ap.may_command
