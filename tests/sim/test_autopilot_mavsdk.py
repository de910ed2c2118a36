"""Fly the sim autopilot with the real MAVSDK core over UDP loopback.

One vehicle and one MAVSDK session serve the whole flight sequence (connect, health,
arm, takeoff, offboard forward, offboard yaw, setpoint loss, land, disarm): the tests
run in file order and each starts where the previous one left the vehicle. The config
only speeds up what the assertions do not measure (boot, climb and landing speeds).
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Iterator
from typing import Any

import pytest
from mavsdk.asyncio.plugins.offboard import VelocityBodyYawspeed, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode

from sim.autopilot import AutopilotConfig, Px4Mode, SimVehicle
from sim.dynamics import DynamicsConfig
from tests.sim.mavsdk_helpers import MavsdkSession, first_matching, free_udp_port

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("test_autopilot_mavsdk")]

TAKEOFF_ALT_M = 3.0
OFFBOARD_LOSS_S = 1.0
DYNAMICS = DynamicsConfig()
FAST_PARAMS = {
    "MIS_TAKEOFF_ALT": TAKEOFF_ALT_M,
    "MPC_TKO_SPEED": 3.0,
    "MPC_TKO_RAMP_T": 0.5,
    "MPC_LAND_SPEED": 1.5,
    "RTL_RETURN_ALT": TAKEOFF_ALT_M + 1.0,
    "COM_OF_LOSS_T": OFFBOARD_LOSS_S,
}


class Flight:
    """The shared vehicle, event loop and MAVSDK session of this module."""

    def __init__(self) -> None:
        self.port = free_udp_port()
        self.vehicle = SimVehicle(
            api_port=self.port,
            dynamics=DYNAMICS,
            params=FAST_PARAMS,
            seed=7,
            config=AutopilotConfig(boot_health_delay_s=0.5),
        )
        self.loop = asyncio.new_event_loop()
        self.session: MavsdkSession | None = None

    def run(self, coro: Any, timeout_s: float = 30.0) -> Any:
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout_s))

    @property
    def mav(self) -> MavsdkSession:
        assert self.session is not None, "an earlier test failed to connect"
        return self.session

    def close(self) -> None:
        if self.session is not None:
            self.session.destroy()
        self.vehicle.stop()
        self.loop.close()


@pytest.fixture(scope="module")
def flight() -> Iterator[Flight]:
    f = Flight()
    f.vehicle.start()
    try:
        yield f
    finally:
        f.close()


async def _local_position(mav: MavsdkSession) -> Any:
    return await first_matching(mav.telemetry.subscribe_position_velocity_ned(), lambda _: True, 3)


async def _yaw_deg(mav: MavsdkSession) -> float:
    att = await first_matching(mav.telemetry.subscribe_attitude_euler(), lambda _: True, 3)
    return float(att.yaw_deg)


async def _wait_stopped(mav: MavsdkSession, timeout_s: float = 5.0) -> Any:
    return await first_matching(
        mav.telemetry.subscribe_position_velocity_ned(),
        lambda pv: math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s) < 0.05,
        timeout_s,
    )


def test_mavsdk_connects(flight: Flight) -> None:
    flight.session = flight.run(MavsdkSession.connect(flight.port))
    assert flight.session.connect_s < 5.0
    # MAVSDK answers on the vehicle's link (its heartbeat, then its requests).
    api = flight.vehicle.links["api"]
    assert flight.vehicle.wait_for(lambda _: api.received_count > 0, 5) is not None


def test_health_becomes_ok(flight: Flight) -> None:
    mav = flight.mav
    ok = flight.run(first_matching(mav.telemetry.subscribe_health_all_ok(), bool, 10))
    assert ok
    health = flight.run(first_matching(mav.telemetry.subscribe_health(), lambda _: True, 3))
    assert health.is_global_position_ok and health.is_home_position_ok and health.is_armable


def test_parameters_read_and_set_through_mavsdk(flight: Flight) -> None:
    mav = flight.mav
    assert flight.run(mav.action.get_takeoff_altitude()) == pytest.approx(TAKEOFF_ALT_M)
    assert flight.run(mav.param.get_param_float("COM_OF_LOSS_T")) == pytest.approx(1.0)
    flight.run(mav.param.set_param_int("COM_OBL_RC_ACT", 0))  # Position: falls through to Return
    assert flight.run(mav.param.get_param_int("COM_OBL_RC_ACT")) == 0
    assert flight.vehicle.params.get_int("COM_OBL_RC_ACT") == 0


def test_arm_then_take_off_to_the_takeoff_altitude(flight: Flight) -> None:
    mav = flight.mav
    flight.run(mav.action.arm())
    assert flight.vehicle.truth().armed
    flight.run(mav.action.takeoff())
    flight.run(first_matching(mav.telemetry.subscribe_in_air(), bool, 10))
    # TAKEOFF ends in HOLD at the takeoff altitude.
    assert flight.vehicle.wait_for(lambda t: t.px4_mode is Px4Mode.HOLD, 15) is not None
    position = flight.run(
        first_matching(
            mav.telemetry.subscribe_position(),
            lambda p: abs(p.relative_altitude_m - TAKEOFF_ALT_M) < 0.3,
            5,
        )
    )
    assert abs(position.relative_altitude_m - TAKEOFF_ALT_M) < 0.3
    assert abs(flight.vehicle.truth().pose.height_m - TAKEOFF_ALT_M) < 0.3


def test_offboard_forward_moves_at_the_modelled_tracked_speed(flight: Flight) -> None:
    mav = flight.mav
    start = flight.run(_wait_stopped(mav))
    heading = math.radians(flight.run(_yaw_deg(mav)))

    async def fly() -> float:
        await mav.offboard.set_velocity_body(VelocityBodyYawspeed(2.0, 0.0, 0.0, 0.0))
        await mav.offboard.start()
        t_started = time.monotonic()
        shown = await first_matching(
            mav.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD, 4
        )
        report_lag = time.monotonic() - t_started
        assert shown == FlightMode.OFFBOARD
        await asyncio.sleep(max(0.0, 3.0 - (time.monotonic() - t_started)))
        await mav.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        return report_lag

    report_lag = flight.run(fly())
    end = flight.run(_wait_stopped(mav))
    d_north = end.position.north_m - start.position.north_m
    d_east = end.position.east_m - start.position.east_m
    along = d_north * math.cos(heading) + d_east * math.sin(heading)
    across = -d_north * math.sin(heading) + d_east * math.cos(heading)
    expected = 3.0 * 2.0 * DYNAMICS.speed_tracking_ratio
    assert along == pytest.approx(expected, rel=0.15)
    assert abs(across) < 0.15 * expected
    # PX4 shows the new mode in its heartbeat late (about a second).
    assert report_lag >= flight.vehicle.config.mode_report_delay_s - 0.05


def test_offboard_yaw_rate_turns_ninety_degrees(flight: Flight) -> None:
    mav = flight.mav
    yaw_before = flight.run(_yaw_deg(mav))

    async def turn() -> None:
        await mav.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0))
        await asyncio.sleep(3.0)
        await mav.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))

    flight.run(turn())
    flight.run(  # let the yaw rate decay
        first_matching(
            mav.telemetry.subscribe_attitude_angular_velocity_body(),
            lambda w: abs(w.yaw_rad_s) < 0.01,
            3,
        )
    )
    turned = (flight.run(_yaw_deg(mav)) - yaw_before + 180.0) % 360.0 - 180.0
    assert turned == pytest.approx(90.0, rel=0.10)


def test_offboard_ned_velocity_is_flown_in_local_frame(flight: Flight) -> None:
    mav = flight.mav

    async def fly_east() -> None:
        yaw = await _yaw_deg(mav)
        await mav.offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, yaw))
        await asyncio.sleep(1.5)

    flight.run(fly_east())
    truth = flight.vehicle.truth()
    assert truth.velocity_ned_m_s[1] > 0.5 * DYNAMICS.speed_tracking_ratio
    assert abs(truth.velocity_ned_m_s[0]) < 0.2
    assert flight.vehicle.last_setpoint() is not None
    assert flight.vehicle.last_setpoint().frame == 1  # type: ignore[union-attr]


def test_lost_setpoints_trigger_the_configured_failsafe(flight: Flight) -> None:
    vehicle = flight.vehicle
    assert vehicle.truth().px4_mode is Px4Mode.OFFBOARD
    # The companion dies mid-offboard: MAVSDK stops streaming.
    flight.mav.destroy()
    flight.session = None
    assert wait_until_sync(lambda: time.monotonic() - _last_setpoint_t(vehicle) > 0.2, 2)
    t_last = _last_setpoint_t(vehicle)
    truth = vehicle.wait_for(lambda t: t.px4_mode is not Px4Mode.OFFBOARD, OFFBOARD_LOSS_S + 2)
    assert truth is not None
    # COM_OBL_RC_ACT 0 (Position) cannot run without RC: PX4 falls through to Return.
    assert truth.px4_mode is Px4Mode.RTL
    t_switch = truth.mode_changes[-1][0]
    assert OFFBOARD_LOSS_S - 0.05 <= t_switch - t_last <= OFFBOARD_LOSS_S + 0.3
    # A new client sees the failsafe mode.
    flight.session = flight.run(MavsdkSession.connect(flight.port))
    shown = flight.run(
        first_matching(
            flight.mav.telemetry.subscribe_flight_mode(),
            lambda m: m == FlightMode.RETURN_TO_LAUNCH,
            5,
        )
    )
    assert shown == FlightMode.RETURN_TO_LAUNCH


def test_land_then_disarm(flight: Flight) -> None:
    mav = flight.mav
    flight.run(mav.action.land())
    assert flight.vehicle.truth().px4_mode is Px4Mode.LAND
    flight.run(first_matching(mav.telemetry.subscribe_in_air(), lambda a: not a, 20))
    flight.run(first_matching(mav.telemetry.subscribe_armed(), lambda a: not a, 10))
    truth = flight.vehicle.truth()
    assert not truth.armed and not truth.in_air
    assert truth.pose.height_m < 0.05


def _last_setpoint_t(vehicle: SimVehicle) -> float:
    last = vehicle.last_setpoint()
    return last.t_monotonic_s if last is not None else 0.0


def wait_until_sync(condition: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True
