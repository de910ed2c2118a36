"""The sim autopilot's MAVLink protocol, checked message by message with pymavlink."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot import AutopilotConfig, Px4Mode, SimVehicle
from sim.autopilot.params import MAV_PARAM_TYPE_INT32, encode_param_value
from tests.sim.mavlink_peer import MavlinkPeer
from tests.sim.mavsdk_helpers import free_udp_port

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_autopilot_protocol")


NAN = math.nan


@pytest.fixture(scope="module")
def link() -> Iterator[tuple[SimVehicle, MavlinkPeer]]:
    port = free_udp_port()
    client = MavlinkPeer(port)
    with SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.2)) as vehicle:
        client.recv("HEARTBEAT", 5)
        yield vehicle, client
    client.sock.close()


def test_heartbeat_says_px4_quadrotor_with_the_mode_encoding(link: tuple) -> None:
    _, client = link
    hb = client.recv("HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode & 1 and not hb.base_mode & 32
    assert hb.custom_mode == Px4Mode.HOLD.custom_mode


def test_message_interval_is_acknowledged_and_applied(link: tuple) -> None:
    vehicle, client = link
    ack = client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 1e6 / 20)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert ack.target_system == 245 and ack.target_component == 190
    assert vehicle.scheduler.rate("ATTITUDE") == pytest.approx(20.0)
    client.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 30)
    interval = client.recv("MESSAGE_INTERVAL")
    assert interval.message_id == 30 and interval.interval_us == 50000
    client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 0)  # back to the default
    assert vehicle.scheduler.rate("ATTITUDE") == pytest.approx(100.0)
    ack = client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1e5)
    assert ack.result == mavlink.MAV_RESULT_DENIED


def test_request_message_answers_version_home_and_refuses_unknown(link: tuple) -> None:
    vehicle, client = link
    vehicle.wait_for(lambda t: t.t_s > 0.3, 3)
    ack = client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    version = client.recv("AUTOPILOT_VERSION")
    assert version.flight_sw_version == 0x010F04FF
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert client.command(520, 1).result == mavlink.MAV_RESULT_ACCEPTED
    assert client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242).result == 0
    home = client.recv("HOME_POSITION")
    assert home.latitude == round(vehicle.config.home_lat_deg * 1e7)
    assert client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 12345).result == 3  # UNSUPPORTED
    assert client.command(31000).result == mavlink.MAV_RESULT_UNSUPPORTED


def test_commands_for_other_components_are_not_answered(link: tuple) -> None:
    _, client = link
    with pytest.raises(AssertionError, match="no COMMAND_ACK"):
        client.send(mavlink.MAVLink_command_long_message(1, 100, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        client.recv("COMMAND_ACK", timeout_s=0.5)


def test_parameters_list_read_and_set_bytewise(link: tuple) -> None:
    vehicle, client = link
    client.send(mavlink.MAVLink_param_request_list_message(1, 1))
    first = client.recv("PARAM_VALUE")
    assert first.param_count == len(vehicle.params)
    client.recv("PARAM_VALUE", where=lambda m: m.param_index == m.param_count - 1)
    client.send(
        mavlink.MAVLink_param_set_message(
            1, 1, b"COM_OBL_RC_ACT", encode_param_value(5, True), MAV_PARAM_TYPE_INT32
        )
    )
    echo = client.recv("PARAM_VALUE", where=lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert echo.param_type == MAV_PARAM_TYPE_INT32
    assert echo.param_value == encode_param_value(5, True)
    assert vehicle.params.get_int("COM_OBL_RC_ACT") == 5
    client.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MPC_XY_CRUISE", -1))
    assert (
        client.recv("PARAM_VALUE", where=lambda m: m.param_id == "MPC_XY_CRUISE").param_value == 5.0
    )
    vehicle.params.set("COM_OBL_RC_ACT", 0)


def test_garbage_is_counted_and_the_link_keeps_working(link: tuple) -> None:
    vehicle, client = link
    assert client.vehicle_addr is not None
    before = vehicle.links["api"].bad_datagrams
    client.sock.sendto(b"\xfd\x09garbage that is not mavlink" * 3, client.vehicle_addr)
    client.send(mavlink.MAVLink_ping_message(12345, 7, 0, 0))
    pong = client.recv("PING", where=lambda m: m.seq == 7)
    assert pong.target_system == 245 and pong.time_usec == 12345
    assert vehicle.links["api"].bad_datagrams > before


def test_body_setpoints_are_rotated_by_yaw_and_logged(link: tuple) -> None:
    vehicle, client = link
    mask = 0b0000_0101_1100_0111  # velocity + yaw rate (MAVSDK's set_velocity_body)
    sp = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_BODY_NED, mask, 0, 0, 0, 1.5, 0.0, -0.2, 0, 0, 0, 0, 0.1
    )
    client.send(sp)
    assert vehicle.wait_for(lambda _: vehicle.last_setpoint() is not None, 2)
    record = vehicle.last_setpoint()
    assert record is not None
    assert (record.frame, record.vx, record.vz) == (8, 1.5, pytest.approx(-0.2))
    assert record.yaw_rate_rad_s == pytest.approx(0.1)
    assert client.command(176, 129, 6, 0).result == mavlink.MAV_RESULT_ACCEPTED  # offboard
    assert vehicle.truth().px4_mode is Px4Mode.OFFBOARD
    assert client.command(176, 129, 4, 3).result == mavlink.MAV_RESULT_ACCEPTED  # hold
