"""Flight link parts that need no vehicle: the telemetry fold, the guards, connect failures."""

from __future__ import annotations

import asyncio
import math
import socket
from types import SimpleNamespace

import pytest

from follow.config import FlightConfig
from follow.core.types import FlightMode, VelocityCommand
from follow.flight_link import (
    FlightLink,
    FlightLinkClosedError,
    FlightLinkConnectError,
    FlightLinkNotAllowedError,
    FlightLinkOffboardError,
    MavsdkFlightLink,
    TelemetryFold,
    flight_mode_from_mavsdk,
)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _pv(n: float, e: float, d: float, vn: float = 0.0) -> SimpleNamespace:
    return SimpleNamespace(
        position=SimpleNamespace(north_m=n, east_m=e, down_m=d),
        velocity=SimpleNamespace(north_m_s=vn, east_m_s=0.0, down_m_s=0.0),
    )


def test_fold_keeps_latest_finite_values_and_update_time() -> None:
    fold = TelemetryFold()
    assert fold.snapshot().t_s == 0.0
    fold.on_position_velocity_ned(_pv(1.0, 2.0, -3.0, vn=0.5), now_s=10.0)
    fold.on_attitude_euler(SimpleNamespace(roll_deg=1.0, pitch_deg=-2.0, yaw_deg=90.0), 10.5)
    fold.on_position_velocity_ned(_pv(math.nan, 4.0, -5.0), now_s=11.0)  # NaN north ignored
    t = fold.snapshot()
    assert (t.north_m, t.east_m, t.down_m, t.height_m) == (1.0, 4.0, -5.0, 5.0)
    assert t.vel_north_m_s == 0.0 and t.yaw_deg == 90.0
    # A judged stream with a non-finite value is not fresh, and is named invalid.
    assert t.t_s == 11.0 and t.t_position_s == 10.0 and t.t_attitude_s == 10.5
    assert t.invalid == "position"
    fold.on_attitude_euler(SimpleNamespace(roll_deg=math.nan, pitch_deg=0.0, yaw_deg=1.0), 11.5)
    assert fold.snapshot().invalid == "attitude,position"
    assert fold.snapshot().t_attitude_s == 10.5
    fold.on_position_velocity_ned(_pv(1.0, 4.0, -5.0), now_s=12.0)
    fold.on_attitude_euler(SimpleNamespace(roll_deg=1.0, pitch_deg=0.0, yaw_deg=1.0), 12.0)
    t = fold.snapshot()
    assert t.invalid == "" and t.t_position_s == 12.0 and t.t_attitude_s == 12.0
    assert fold.stream_counts() == {"position": 3, "attitude": 3}  # what rates are judged on


def test_fold_modes_flags_battery_home_health() -> None:
    fold = TelemetryFold()
    fold.on_flight_mode(SimpleNamespace(name="OFFBOARD"), 1.0)
    fold.on_armed(True, 1.0)
    fold.on_in_air(True, 1.0)
    fold.on_battery(SimpleNamespace(remaining_percent=76.5, voltage_v=15.9), 1.0)
    fold.on_home(
        SimpleNamespace(latitude_deg=47.39, longitude_deg=8.54, absolute_altitude_m=488.0), 1.0
    )
    fold.on_position(
        SimpleNamespace(
            latitude_deg=47.3901,
            longitude_deg=8.5401,
            absolute_altitude_m=498.0,
            relative_altitude_m=10.0,
        ),
        1.0,
    )
    health = dict.fromkeys(
        (
            "is_gyrometer_calibration_ok",
            "is_accelerometer_calibration_ok",
            "is_magnetometer_calibration_ok",
            "is_local_position_ok",
            "is_global_position_ok",
            "is_home_position_ok",
        ),
        True,
    )
    fold.on_health(SimpleNamespace(**health), 1.0)
    t = fold.snapshot()
    assert t.flight_mode is FlightMode.OFFBOARD and t.armed and t.in_air and t.health_ok
    assert (t.battery_remaining_pct, t.battery_voltage_v) == (76.5, 15.9)
    assert t.home_valid and t.home_latitude_deg == 47.39 and t.relative_altitude_m == 10.0
    fold.on_health(SimpleNamespace(**{**health, "is_home_position_ok": False}), 2.0)
    assert not fold.snapshot().health_ok


def test_connection_state_is_not_fresh_telemetry() -> None:
    fold = TelemetryFold()
    fold.on_armed(False, 5.0)
    fold.on_connected(True, 9.0)
    assert fold.snapshot().connected and fold.snapshot().t_s == 5.0


def test_flight_mode_mapping_by_name() -> None:
    from mavsdk.asyncio.plugins.telemetry import FlightMode as MavsdkFlightMode

    for mode in MavsdkFlightMode:
        assert flight_mode_from_mavsdk(mode).value == mode.name
    assert flight_mode_from_mavsdk(SimpleNamespace(name="WEIRD")) is FlightMode.UNKNOWN


def test_is_a_flight_link() -> None:
    assert isinstance(MavsdkFlightLink(FlightConfig()), FlightLink)


def test_actions_need_a_connection_and_permission() -> None:
    async def scenario() -> None:
        link = MavsdkFlightLink(FlightConfig(allow_arm=True))
        with pytest.raises(FlightLinkClosedError):
            await link.arm()
        with pytest.raises(FlightLinkClosedError):
            await link.send(VelocityCommand(forward_m_s=1.0))
        with pytest.raises(FlightLinkNotAllowedError, match="allow_takeoff"):
            await link.takeoff(5.0)
        with pytest.raises(FlightLinkNotAllowedError, match="allow_arm"):
            await MavsdkFlightLink(FlightConfig()).arm()

    asyncio.run(scenario())


def test_non_finite_setpoint_refused() -> None:
    with pytest.raises(FlightLinkOffboardError, match="NOT_FINITE"):
        MavsdkFlightLink._setpoint(VelocityCommand(forward_m_s=math.nan))
    sp = MavsdkFlightLink._setpoint(VelocityCommand(1.0, -0.5, 0.25, 12.0))
    assert (sp.forward_m_s, sp.right_m_s, sp.down_m_s, sp.yawspeed_deg_s) == (1.0, -0.5, 0.25, 12.0)


@pytest.mark.integration
@pytest.mark.timeout(60)
def test_connect_gives_up_after_retries_and_destroys_every_instance() -> None:
    config = FlightConfig(
        url=f"udpin://127.0.0.1:{_free_udp_port()}",
        connect_timeout_s=0.3,
        connect_retries=2,
        retry_backoff_s=0.05,
    )
    link = MavsdkFlightLink(config)

    async def scenario() -> None:
        with pytest.raises(FlightLinkConnectError, match="after 3 attempt"):
            async with link:
                pass

    asyncio.run(scenario())
    assert link.connect_attempts == 3
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 3
    assert not link.connected


@pytest.mark.integration
@pytest.mark.timeout(60)
def test_bad_url_is_a_connect_error() -> None:
    link = MavsdkFlightLink(FlightConfig(url="udpin://localhost:14540", connect_retries=3))

    async def scenario() -> None:
        with pytest.raises(FlightLinkConnectError, match="refused") as info:
            await link.connect()
        assert info.value.__cause__ is not None

    asyncio.run(scenario())
    assert link.connect_attempts == 1
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_health_gate_names_what_is_missing() -> None:
    from follow.core.types import Telemetry
    from follow.flight_link.mavsdk_link import _missing_for_flight

    t = Telemetry(health_ok=False, home_valid=True, t_position_s=5.0, t_attitude_s=0.0)
    assert _missing_for_flight(t) == [
        "sensor and position health (MAVSDK health checks)",
        "attitude",
    ]
    ready = Telemetry(health_ok=True, home_valid=True, t_position_s=1.0, t_attitude_s=1.0)
    assert _missing_for_flight(ready) == []
