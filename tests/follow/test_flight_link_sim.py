"""The MAVSDK flight link against the sim autopilot over real MAVLink UDP."""

from __future__ import annotations

import asyncio
import math
import socket
import threading
import time

import pytest

from follow.config import FlightConfig
from follow.core.types import FlightMode, VelocityCommand
from follow.flight_link import FlightLinkHealthError, MavsdkFlightLink
from sim.autopilot import AutopilotConfig, SimVehicle
from sim.dynamics import DynamicsConfig

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]

BODY_NED = 8


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _config(port: int, **kw: object) -> FlightConfig:
    values: dict[str, object] = {
        "url": f"udpin://127.0.0.1:{port}",
        "connect_timeout_s": 10.0,
        "connect_retries": 1,
        "health_timeout_s": 20.0,
        "allow_arm": True,
        "allow_takeoff": True,
        "takeoff_alt_m": 3.0,
    }
    values.update(kw)
    return FlightConfig(**values)  # type: ignore[arg-type]


def test_connect_arm_takeoff_offboard_stop_and_destroy() -> None:
    port = _free_udp_port()
    vehicle = SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.5))
    link = MavsdkFlightLink(_config(port))

    async def scenario() -> None:
        async with link:
            t = link.telemetry()
            assert t.connected and t.health_ok and t.home_valid
            assert time.monotonic() - t.t_s < 1.0

            await link.arm()
            assert await link.wait_telemetry(lambda t: t.armed, 10.0)
            await link.takeoff(3.0)
            assert await link.wait_telemetry(lambda t: t.in_air and t.height_m > 2.5, 60.0)
            assert abs(t.relative_altitude_m) < 1.0  # the snapshot taken before is unchanged

            await link.start_offboard(VelocityCommand.zero())
            assert link.offboard_active
            assert vehicle.wait_for(lambda v: v.mode is FlightMode.OFFBOARD, 5.0) is not None
            assert await link.wait_telemetry(lambda t: t.flight_mode is FlightMode.OFFBOARD, 10.0)

            await link.send(VelocityCommand(forward_m_s=1.0, right_m_s=-0.5, yaw_rate_deg_s=10.0))

            def sent() -> bool:
                last = vehicle.last_setpoint()
                return last is not None and last.vx == pytest.approx(1.0)

            assert await _until(sent, 5.0)
            last = vehicle.last_setpoint()
            assert last is not None and last.frame == BODY_NED
            assert last.vy == pytest.approx(-0.5)
            assert last.yaw_rate_rad_s == pytest.approx(math.radians(10.0), rel=1e-4)
            # MAVSDK keeps streaming the latest setpoint on its own (about 20 Hz).
            count = len(vehicle.setpoint_log())
            await asyncio.sleep(0.5)
            assert len(vehicle.setpoint_log()) >= count + 4

            await link.stop_offboard()
            assert not link.offboard_active
            assert vehicle.wait_for(lambda v: v.mode is FlightMode.HOLD, 5.0) is not None
            count = len(vehicle.setpoint_log())
            await asyncio.sleep(0.5)
            assert len(vehicle.setpoint_log()) <= count + 1  # streaming stopped

            await link.land()
            assert vehicle.wait_for(lambda v: v.mode is FlightMode.LAND, 5.0) is not None

    with vehicle:
        asyncio.run(scenario())
    assert not link.connected
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_telemetry_goes_stale_when_the_vehicle_stops_and_recovers() -> None:
    port = _free_udp_port()
    config = AutopilotConfig(boot_health_delay_s=0.2)
    link = MavsdkFlightLink(_config(port), require_health=False)

    async def scenario() -> None:
        with SimVehicle(api_port=port, config=config):
            await link.connect()
            assert await link.wait_telemetry(lambda t: t.t_position_s > 0, 10.0)
            fresh = link.telemetry()
            assert time.monotonic() - fresh.t_s < 0.5
        # The vehicle is gone: updates stop and MAVSDK reports the link down (3 s).
        stopped_s = time.monotonic()
        assert await link.wait_telemetry(lambda t: not t.connected, 10.0)
        stale = link.telemetry()
        assert stale.t_s < stopped_s + 0.2
        assert time.monotonic() - stale.t_s > 1.0
        # A vehicle on the same port again: the same link picks it up.
        with SimVehicle(api_port=port, config=config):
            assert await link.wait_telemetry(
                lambda t: t.connected and time.monotonic() - t.t_s < 0.5, 10.0
            )
        await link.close()

    asyncio.run(scenario())
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_health_gate_times_out_and_releases() -> None:
    port = _free_udp_port()
    vehicle = SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=60.0))
    link = MavsdkFlightLink(_config(port, health_timeout_s=1.5))

    async def scenario() -> None:
        with pytest.raises(
            FlightLinkHealthError, match=r"not ready to fly .*: no sensor and position health"
        ):
            await link.connect()

    with vehicle:
        asyncio.run(scenario())
    assert not link.connected
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


async def _until(predicate: object, timeout_s: float) -> bool:
    assert callable(predicate)
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.01)
    return True


def test_emergency_stop_works_while_the_event_loop_is_blocked() -> None:
    port = _free_udp_port()
    vehicle = SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.5))
    link = MavsdkFlightLink(_config(port))
    outcome: dict[str, object] = {}

    def watchdog() -> None:  # what a dead-man's switch thread would do
        outcome["t_s"] = time.monotonic()
        outcome["result"] = link.emergency_stop()

    async def scenario() -> None:
        async with link:
            await link.arm()
            await link.takeoff(3.0)
            assert await link.wait_telemetry(lambda t: t.in_air and t.height_m > 2.5, 60.0)
            await link.start_offboard(VelocityCommand(forward_m_s=2.0))
            assert vehicle.wait_for(lambda v: v.mode is FlightMode.OFFBOARD, 5.0) is not None
            thread = threading.Timer(0.3, watchdog)
            thread.start()
            time.sleep(1.5)  # the event loop is stuck: only the watchdog thread can act
            thread.join(10.0)
            assert outcome["result"] == "offboard_stopped"
            assert not link.offboard_active
            held = vehicle.wait_for(lambda v: v.mode is FlightMode.HOLD, 5.0)
            assert held is not None
            log = vehicle.setpoint_log()
            t_stop = float(outcome["t_s"])  # type: ignore[arg-type]
            after = [r for r in log if r.t_monotonic_s > t_stop + 0.5]
            assert all(r.vx == 0.0 for r in after)  # nothing but zero once stopped
            zero = [r for r in log if r.t_monotonic_s > t_stop and r.vx == 0.0]
            assert zero and zero[0].t_monotonic_s - t_stop < 0.5

    with vehicle:
        asyncio.run(scenario())
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_refused_action_becomes_our_error_with_the_cause() -> None:
    from mavsdk.plugins.action import ActionError

    from follow.flight_link import FlightLinkCommandError

    port = _free_udp_port()
    link = MavsdkFlightLink(_config(port))

    async def scenario() -> None:
        async with link:
            with pytest.raises(FlightLinkCommandError) as info:
                await link.takeoff(3.0)  # not armed: PX4 denies it
            assert info.value.action == "takeoff" and info.value.result == "COMMAND_DENIED"
            assert isinstance(info.value.__cause__, ActionError)

    with SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.2)):
        asyncio.run(scenario())
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_stop_setpoints_commands_no_mode() -> None:
    port = _free_udp_port()
    vehicle = SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.2))
    link = MavsdkFlightLink(_config(port))

    async def scenario() -> None:
        async with link:
            await link.start_offboard(VelocityCommand(forward_m_s=0.5))
            assert vehicle.wait_for(lambda v: v.mode is FlightMode.OFFBOARD, 5.0) is not None
            changes = len(vehicle.truth().mode_changes)
            await link.stop_setpoints()
            assert not link.offboard_active
            assert await _until(lambda: (s := vehicle.last_setpoint()) is not None and s.vx == 0, 5)
            await asyncio.sleep(0.5)
            truth = vehicle.truth()
            assert truth.mode is FlightMode.OFFBOARD  # we commanded nothing
            assert len(truth.mode_changes) == changes
        # Closing did not command Hold either (offboard was no longer ours); the vehicle's
        # own offboard-loss failsafe comes only a second after the last setpoint.
        assert vehicle.truth().mode is FlightMode.OFFBOARD

    with vehicle:
        asyncio.run(scenario())


def test_pilot_hold_then_stop_setpoints_ends_the_stream() -> None:
    from pymavlink import mavutil

    port, gcs_port = _free_udp_port(), _free_udp_port()
    vehicle = SimVehicle(
        api_port=port, gcs_port=gcs_port, config=AutopilotConfig(boot_health_delay_s=0.2)
    )
    link = MavsdkFlightLink(_config(port))

    async def scenario() -> None:
        async with link:
            await link.arm()
            await link.takeoff(3.0)
            assert await link.wait_telemetry(lambda t: t.in_air and t.height_m > 2.5, 60.0)
            await link.start_offboard(VelocityCommand(forward_m_s=1.0))
            assert await link.wait_telemetry(lambda t: t.flight_mode is FlightMode.OFFBOARD, 10.0)
            pilot = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
            try:
                assert pilot.wait_heartbeat(timeout=5) is not None
                # The pilot's ground station commands Hold (DO_SET_MODE, PX4 main 4 sub 3).
                pilot.mav.command_long_send(1, 1, 176, 0, 1 | 128, 4, 3, 0, 0, 0, 0)
                assert await link.wait_telemetry(lambda t: t.flight_mode is FlightMode.HOLD, 10.0)
            finally:
                pilot.close()
            await link.stop_setpoints()
            stopped_s = time.monotonic()
            await asyncio.sleep(6.0)  # MAVSDK ends its resend once HOLD shows (~1 s)
            after = [r for r in vehicle.setpoint_log() if r.t_monotonic_s > stopped_s]
            assert all(r.vx == 0.0 for r in after)
            # MAVSDK ends its own resend once heartbeats stop showing OFFBOARD: about 1 s,
            # several on a loaded machine (mode report lag plus the 1 Hz heartbeat).
            assert not after or after[-1].t_monotonic_s - stopped_s < 5.0
            assert vehicle.truth().mode is FlightMode.HOLD  # the pilot's mode, left alone

    with vehicle:
        asyncio.run(scenario())
    assert vehicle.truth().mode is FlightMode.HOLD


def test_ardupilot_health_gate_names_what_arducopter_reports_missing() -> None:
    port = _free_udp_port()
    config = AutopilotConfig(boot_health_delay_s=60.0, autopilot="ardupilot")
    link = MavsdkFlightLink(_config(port, health_timeout_s=3.0))

    async def scenario() -> str:
        with pytest.raises(FlightLinkHealthError) as caught:
            await link.connect()
        return str(caught.value)

    with SimVehicle(api_port=port, config=config):
        message = asyncio.run(scenario())
    # ArduCopter before its EKF has GPS: the link asked for the streams and read them.
    assert "not ready to fly" in message
    assert "pre-arm checks (SYS_STATUS)" in message, message
    assert "EKF absolute horizontal position" in message, message
    assert "GPS 3D fix (fix type 1)" in message, message
    assert "MAVSDK health" not in message, message
    assert link.autopilot == "ardupilot"
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_ardupilot_streams_asked_for_again_after_the_autopilot_restarts() -> None:
    port = _free_udp_port()
    config = AutopilotConfig(boot_health_delay_s=0.2, autopilot="ardupilot")
    link = MavsdkFlightLink(_config(port), require_health=False)

    async def scenario() -> tuple[bool, bool]:
        with SimVehicle(api_port=port, config=config):
            await link.connect()
            first = await link.wait_telemetry(lambda t: t.t_position_s > 0, 10.0)
        await link.wait_telemetry(lambda t: not t.connected, 10.0)
        # A rebooted ArduCopter streams only heartbeats until it is asked again.
        with SimVehicle(api_port=port, config=config):
            since_s = time.monotonic()
            again = await link.wait_telemetry(
                lambda t: t.connected and t.t_position_s > since_s, 20.0
            )
        await link.close()
        return first, again

    first, again = asyncio.run(scenario())
    assert first, "no local position from the first autopilot"
    assert again, "local position did not come back after the autopilot restarted"
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_ardupilot_home_seen_by_a_link_that_connects_after_home_was_set() -> None:
    # ArduCopter sends HOME_POSITION once, when home is set; a companion that starts (or
    # restarts) later must still learn it, or the health gate never opens. MAVSDK's own
    # request for it at discovery was answered and still lost now and then (`follow run`
    # 3 s after the vehicle: 4 of 6 starts stuck on "no home position"), so the link asks
    # for the message at an interval.
    port = _free_udp_port()
    config = AutopilotConfig(boot_health_delay_s=0.5, autopilot="ardupilot")
    link = MavsdkFlightLink(_config(port, health_timeout_s=15.0))

    async def scenario() -> bool:
        await link.connect()
        home = link.telemetry().home_valid
        # The rate requests go out from a task after connect: wait for the vehicle to
        # have the HOME_POSITION stream before closing the link.
        deadline = time.monotonic() + 10.0
        while vehicle.scheduler.rate("HOME_POSITION") <= 0.0 and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        await link.close()
        return home

    with SimVehicle(api_port=port, config=config) as vehicle:
        deadline = time.monotonic() + 10.0
        while not vehicle.commander.health_ok and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(3.5)  # home set and sent with the next heartbeat, to nobody
        assert asyncio.run(scenario())
        assert vehicle.scheduler.rate("HOME_POSITION") > 0.0  # asked for as a stream
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1


def test_speed_ratio_measured_through_mavsdk_telemetry() -> None:
    # The sim vehicle flies 0.78 of a horizontal offboard setpoint (as a PX4 SITL did): the
    # app's estimate, fed from the link's telemetry as the control tick feeds it, finds it.
    from follow.estimation.speed_ratio import SpeedRatioEstimator

    port = _free_udp_port()
    vehicle = SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.5))
    link = MavsdkFlightLink(_config(port))
    estimator = SpeedRatioEstimator()
    expected = DynamicsConfig().speed_tracking_ratio  # the sim vehicle's default airframe

    async def scenario() -> None:
        async with link:
            await link.arm()
            await link.takeoff(3.0)
            assert await link.wait_telemetry(lambda t: t.in_air and t.height_m > 2.5, 60.0)
            command = VelocityCommand(forward_m_s=3.0, right_m_s=1.0, yaw_rate_deg_s=5.0)
            await link.start_offboard(VelocityCommand.zero())
            previous = link.telemetry()
            await link.send(command)
            for _ in range(int(8.0 * 30)):  # 8 s of 30 Hz ticks
                await asyncio.sleep(1.0 / 30.0)
                tel = link.telemetry()
                estimator.observe(tel, previous, command, flying_ours=True)
                previous = tel
                await link.send(command)
            await link.stop_offboard()

    with vehicle:
        asyncio.run(scenario())
    assert estimator.evidence_s > 3.0
    assert estimator.ratio == pytest.approx(expected, abs=0.05)
