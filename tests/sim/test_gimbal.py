"""The sim gimbal: the model (limits, slew, lag, rates, timeout, stabilisation), the
control rules of its manager, and the manager on the wire (pymavlink, no MAVSDK)."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot import (
    AutopilotConfig,
    Gimbal,
    GimbalConfig,
    GimbalConfigError,
    GimbalControl,
    SimVehicle,
)
from sim.autopilot.gimbal import pitch_yaw_from_quaternion, quaternion_from_pitch_yaw
from sim.autopilot.params import MAV_PARAM_TYPE_INT32, encode_param_value
from tests.sim.mavlink_peer import MavlinkPeer
from tests.sim.mavsdk_helpers import free_udp_port

DT_S = 0.01
NAN = math.nan
rad = math.radians


def _run(g: Gimbal, seconds: float, vehicle_yaw_rad: float = 0.0) -> None:
    for _ in range(round(seconds / DT_S)):
        g.step(DT_S, vehicle_yaw_rad)


def _deg(value_rad: float) -> float:
    return math.degrees(value_rad)


# -- configuration ----------------------------------------------------------------------


def test_defaults_are_off_with_the_specified_limits_and_response() -> None:
    c = GimbalConfig()
    assert not c.enabled
    assert (c.pitch_min_deg, c.pitch_max_deg, c.yaw_min_deg, c.yaw_max_deg) == (-90, 30, -160, 160)
    assert (c.slew_rate_deg_s, c.lag_time_constant_s, c.rate_timeout_s) == (90.0, 0.08, 1.0)
    assert (c.attitude_status_rate_hz, c.start_pitch_deg) == (20.0, -20.0)
    assert not AutopilotConfig().gimbal.enabled


@pytest.mark.parametrize(
    "bad",
    [
        {"pitch_min_deg": 40.0},
        {"yaw_min_deg": 10.0},
        {"yaw_max_deg": 200.0},
        {"slew_rate_deg_s": 0.0},
        {"lag_time_constant_s": -0.1},
        {"attitude_status_rate_hz": NAN},
    ],
)
def test_bad_configuration_is_refused(bad: dict[str, float]) -> None:
    with pytest.raises(GimbalConfigError):
        GimbalConfig(**bad)  # type: ignore[arg-type]


# -- the model --------------------------------------------------------------------------


def test_starts_at_the_start_pitch_looking_ahead() -> None:
    a = Gimbal(GimbalConfig(start_pitch_deg=-30.0), vehicle_yaw_rad=rad(40)).attitude()
    assert _deg(a.pitch_rad) == pytest.approx(-30.0)
    assert a.yaw_rad == 0.0 and _deg(a.yaw_ned_rad) == pytest.approx(40.0)
    assert not a.yaw_lock


def test_a_small_step_follows_the_first_order_lag() -> None:
    g = Gimbal(GimbalConfig(start_pitch_deg=0.0))
    g.set_angles(rad(-2.0), 0.0)
    _run(g, 0.08)  # one time constant: 1/e of the step left
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-2.0 * (1 - math.exp(-1)), abs=0.02)
    _run(g, 1.0)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-2.0, abs=1e-3)


def test_a_large_step_is_slew_rate_limited() -> None:
    g = Gimbal(GimbalConfig(start_pitch_deg=0.0))
    g.set_angles(rad(-90.0), rad(120.0))
    _run(g, 0.5)
    a = g.attitude()
    assert _deg(a.pitch_rad) == pytest.approx(-45.0, abs=0.5)  # 90 deg/s for 0.5 s
    assert _deg(a.yaw_rad) == pytest.approx(45.0, abs=0.5)
    assert _deg(a.pitch_rate_rad_s) == pytest.approx(-90.0, abs=0.5)
    _run(g, 1.5)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-90.0, abs=0.01)
    assert _deg(g.attitude().yaw_rad) == pytest.approx(120.0, abs=0.01)


def test_angle_targets_are_clamped_to_the_limits() -> None:
    g = Gimbal()
    g.set_angles(rad(60.0), rad(-175.0))
    assert _deg(g.commanded().pitch_rad) == pytest.approx(30.0)
    assert _deg(g.commanded().yaw_rad) == pytest.approx(-160.0)
    _run(g, 3.0)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(30.0, abs=0.01)
    assert _deg(g.attitude().yaw_rad) == pytest.approx(-160.0, abs=0.01)


def test_an_angle_with_a_rate_goes_there_at_that_rate() -> None:
    g = Gimbal(GimbalConfig(start_pitch_deg=0.0))
    g.command(pitch_rad=rad(-40.0), pitch_rate_rad_s=rad(20.0))
    _run(g, 1.0)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-20.0, abs=0.5)
    _run(g, 1.5)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-40.0, abs=0.05)


def test_a_rate_integrates_the_target_while_renewed() -> None:
    g = Gimbal(GimbalConfig(start_pitch_deg=0.0))
    for _ in range(4):  # renewed every 0.5 s: no timeout
        g.set_rates(rad(10.0), rad(-20.0))
        _run(g, 0.5)
    command = g.commanded()
    assert _deg(command.pitch_rad) == pytest.approx(20.0, abs=0.1)
    assert _deg(command.yaw_rad) == pytest.approx(-40.0, abs=0.1)
    assert command.pitch_rate_rad_s == pytest.approx(rad(10.0))
    a = g.attitude()  # lags the target by about rate * tau
    assert _deg(a.pitch_rad) == pytest.approx(20.0 - 10.0 * 0.08, abs=0.1)
    assert _deg(a.yaw_rate_rad_s) == pytest.approx(-20.0, abs=0.2)


def test_a_rate_times_out_to_zero_after_one_second() -> None:
    g = Gimbal(GimbalConfig(start_pitch_deg=0.0))
    g.set_rates(0.0, rad(30.0))
    _run(g, 3.0)
    assert g.commanded().yaw_rate_rad_s == 0.0
    assert _deg(g.attitude().yaw_rad) == pytest.approx(30.0, abs=0.4)  # 1 s of 30 deg/s
    assert abs(g.attitude().yaw_rate_rad_s) < 1e-3


def test_a_rate_stops_at_the_limit() -> None:
    g = Gimbal()
    for _ in range(10):
        g.set_rates(rad(40.0), rad(90.0))
        _run(g, 0.5)
    assert _deg(g.commanded().pitch_rad) == pytest.approx(30.0)
    assert _deg(g.commanded().yaw_rad) == pytest.approx(160.0)
    assert _deg(g.attitude().yaw_rad) == pytest.approx(160.0, abs=0.01)


def test_an_unset_axis_keeps_what_it_was_doing() -> None:
    g = Gimbal(GimbalConfig(start_pitch_deg=0.0))
    g.command(pitch_rad=rad(-30.0), yaw_rad=rad(10.0))
    g.command(yaw_rad=rad(50.0))  # pitch unset
    _run(g, 2.0)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-30.0, abs=0.01)
    assert _deg(g.attitude().yaw_rad) == pytest.approx(50.0, abs=0.01)


def test_yaw_follow_turns_with_the_vehicle() -> None:
    g = Gimbal()
    g.set_angles(rad(-20.0), rad(30.0))
    for k in range(200):  # the vehicle turns 90 deg in 2 s
        g.step(DT_S, rad(90.0) * (k + 1) / 200)
    a = g.attitude()
    assert _deg(a.yaw_rad) == pytest.approx(30.0, abs=0.01)
    assert _deg(a.yaw_ned_rad) == pytest.approx(120.0, abs=0.01)


def test_yaw_lock_holds_north_while_the_vehicle_turns_and_stops_at_the_limit() -> None:
    g = Gimbal()
    g.set_angles(rad(-20.0), rad(20.0), yaw_lock=True)
    _run(g, 1.0)
    assert g.attitude().yaw_lock
    assert _deg(g.attitude().yaw_ned_rad) == pytest.approx(20.0, abs=0.01)
    for k in range(100):  # the vehicle turns 100 deg in 1 s
        g.step(DT_S, rad(100.0) * (k + 1) / 100)
    a = g.attitude()
    assert _deg(a.yaw_ned_rad) == pytest.approx(20.0, abs=0.01)  # stabilised in yaw
    assert _deg(a.yaw_rad) == pytest.approx(-80.0, abs=0.01)
    for k in range(100):  # on to 200 deg: the gimbal can look only 160 deg aside
        g.step(DT_S, rad(100.0 + 100.0 * (k + 1) / 100))
    _run(g, 1.0, rad(200.0))
    assert _deg(g.attitude().yaw_rad) == pytest.approx(-160.0, abs=0.01)


def test_switching_yaw_frame_keeps_pointing_the_same_way() -> None:
    g = Gimbal(vehicle_yaw_rad=rad(50.0))
    g.set_angles(rad(-10.0), rad(30.0))
    _run(g, 1.0, rad(50.0))
    g.command(yaw_lock=True)
    assert _deg(g.commanded().yaw_rad) == pytest.approx(80.0)
    _run(g, 0.5, rad(50.0))
    assert _deg(g.attitude().yaw_ned_rad) == pytest.approx(80.0, abs=0.01)


def test_a_failed_gimbal_stays_where_it_is() -> None:
    g = Gimbal()
    g.failed = True
    g.set_angles(rad(-60.0), rad(90.0))
    _run(g, 2.0)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-20.0)
    assert g.attitude().yaw_rad == 0.0
    g.failed = False
    _run(g, 2.0)
    assert _deg(g.attitude().pitch_rad) == pytest.approx(-60.0, abs=0.01)


@pytest.mark.parametrize("pitch_deg", [-90.0, -45.0, 0.0, 30.0])
@pytest.mark.parametrize("yaw_deg", [-150.0, 0.0, 75.0])
def test_quaternions_round_trip(pitch_deg: float, yaw_deg: float) -> None:
    pitch, yaw = pitch_yaw_from_quaternion(quaternion_from_pitch_yaw(rad(pitch_deg), rad(yaw_deg)))
    assert _deg(pitch) == pytest.approx(pitch_deg, abs=1e-6)
    assert _deg(yaw) == pytest.approx(yaw_deg, abs=1e-4)


def test_quaternion_roll_is_dropped() -> None:
    # MAVSDK's mavlink_euler_to_quaternion(roll 10, pitch -30, yaw 45), ZYX.
    r, p, y = rad(10.0) / 2, rad(-30.0) / 2, rad(45.0) / 2
    q = (
        math.cos(r) * math.cos(p) * math.cos(y) + math.sin(r) * math.sin(p) * math.sin(y),
        math.sin(r) * math.cos(p) * math.cos(y) - math.cos(r) * math.sin(p) * math.sin(y),
        math.cos(r) * math.sin(p) * math.cos(y) + math.sin(r) * math.cos(p) * math.sin(y),
        math.cos(r) * math.cos(p) * math.sin(y) - math.sin(r) * math.sin(p) * math.cos(y),
    )
    pitch, yaw = pitch_yaw_from_quaternion(q)
    assert (_deg(pitch), _deg(yaw)) == (pytest.approx(-30.0), pytest.approx(45.0))


# -- control ----------------------------------------------------------------------------

APP = (1, 195)
GCS = (255, 190)


def test_configure_takes_leaves_and_releases_control() -> None:
    c = GimbalControl().configured(APP, (1, 195), (1, 195))  # what MAVSDK sends
    assert c == GimbalControl(1, 195, 1, 195) and c.is_primary(*APP)
    c = c.configured(GCS, (-2, -2), (-1, -1))  # the GCS takes primary, leaves secondary
    assert c == GimbalControl(255, 190, 1, 195)
    assert c.is_primary(*GCS) and not c.is_primary(*APP)
    assert c.configured(APP, (-3, -3), (-3, -3)) == GimbalControl(255, 190, 0, 0)
    c = c.configured(GCS, (-3, -3), (NAN, NAN))  # NaN: leave
    assert c == GimbalControl(0, 0, 1, 195) and not c.is_primary(0, 0)
    assert c.configured(GCS, (0, 0), (0, 0)) == GimbalControl()


@pytest.mark.parametrize("bad", [(-4, 0), (256, 1), (1.5, 1)])
def test_configure_refuses_bad_ids(bad: tuple[float, float]) -> None:
    with pytest.raises(ValueError):
        GimbalControl().configured(GCS, bad, (-1, -1))


# -- the manager on the wire ------------------------------------------------------------


@pytest.fixture
def wire() -> Iterator[tuple[SimVehicle, MavlinkPeer, MavlinkPeer]]:
    api, gcs = free_udp_port(), free_udp_port()
    app, station = MavlinkPeer(api, *APP), MavlinkPeer(gcs, *GCS)
    config = AutopilotConfig(boot_health_delay_s=0.2, gimbal=GimbalConfig(enabled=True))
    try:
        with SimVehicle(api_port=api, gcs_port=gcs, config=config) as vehicle:
            app.recv("HEARTBEAT", 5)
            station.recv("HEARTBEAT", 5)
            yield vehicle, app, station
    finally:
        app.close()
        station.close()


def _settled(vehicle: SimVehicle, pitch_deg: float, yaw_deg: float) -> bool:
    def near(t: Any) -> bool:
        return abs(t.gimbal.pitch_deg - pitch_deg) < 0.1 and abs(t.gimbal.yaw_deg - yaw_deg) < 0.1

    return vehicle.wait_for(near, 3.0) is not None


def test_manager_information_names_the_device_and_its_limits(wire: tuple) -> None:
    _, app, _ = wire
    ack = app.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 280)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    info = app.recv("GIMBAL_MANAGER_INFORMATION")
    assert (info.get_srcSystem(), info.get_srcComponent(), info.gimbal_device_id) == (1, 1, 154)
    for flag in ("HAS_PITCH_AXIS", "HAS_YAW_AXIS", "HAS_YAW_FOLLOW", "HAS_YAW_LOCK"):
        assert info.cap_flags & getattr(mavlink, f"GIMBAL_MANAGER_CAP_FLAGS_{flag}")
    assert not info.cap_flags & mavlink.GIMBAL_MANAGER_CAP_FLAGS_HAS_ROLL_AXIS
    limits = (info.pitch_min, info.pitch_max, info.yaw_min, info.yaw_max)
    assert [_deg(x) for x in limits] == pytest.approx([-90, 30, -160, 160], abs=1e-4)
    ack = app.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 283, target_component=154)
    assert (ack.get_srcComponent(), ack.result) == (154, mavlink.MAV_RESULT_ACCEPTED)
    device = app.recv("GIMBAL_DEVICE_INFORMATION")
    assert device.get_srcComponent() == 154 and device.gimbal_device_id == 0


def test_device_streams_its_attitude_in_the_vehicle_frame(wire: tuple) -> None:
    vehicle, app, _ = wire
    app.recv("HEARTBEAT", where=lambda m: m.get_srcComponent() == 154)
    t0 = time.monotonic()
    statuses = [app.recv("GIMBAL_DEVICE_ATTITUDE_STATUS") for _ in range(10)]
    assert 10 / (time.monotonic() - t0) == pytest.approx(20.0, rel=0.35)
    s = statuses[-1]
    assert s.get_srcComponent() == 154 and s.gimbal_device_id == 0
    assert s.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    assert not s.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    pitch, yaw = pitch_yaw_from_quaternion(tuple(s.q))
    assert _deg(pitch) == pytest.approx(vehicle.truth().gimbal.pitch_deg, abs=0.01)
    assert _deg(yaw) == pytest.approx(0.0, abs=0.01)
    assert s.delta_yaw == pytest.approx(vehicle.truth().pose.yaw_rad, abs=1e-3)
    status = app.recv("GIMBAL_MANAGER_STATUS")
    assert (status.gimbal_device_id, status.primary_control_sysid) == (154, 0)


def test_only_the_primary_controller_moves_the_gimbal(wire: tuple) -> None:
    vehicle, app, station = wire
    pitchyaw = mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    configure = mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
    assert app.command(pitchyaw, -45, 30, NAN, NAN, 0, 0, 154).result == mavlink.MAV_RESULT_DENIED
    assert app.command(configure, -2, -2, -1, -1, 0, 0, 154).result == mavlink.MAV_RESULT_ACCEPTED
    # the change is told at once, on every link
    status = station.recv("GIMBAL_MANAGER_STATUS", 0.5, where=lambda m: m.primary_control_sysid)
    assert (status.primary_control_sysid, status.primary_control_compid) == APP
    assert app.command(pitchyaw, -45, 30, NAN, NAN, 0, 0, 154).result == mavlink.MAV_RESULT_ACCEPTED
    assert _settled(vehicle, -45.0, 30.0)
    station.send(
        mavlink.MAVLink_gimbal_manager_set_pitchyaw_message(1, 1, 0, 0, 0.0, 0.0, NAN, NAN)
    )
    time.sleep(0.5)
    assert vehicle.handler.ignored_gimbal_setpoints == 1
    assert _settled(vehicle, -45.0, 30.0)
    # the station takes over: the app's commands are denied, the station's obeyed
    assert station.command(configure, 255, 190, -1, -1, 0, 0, 0).result == 0
    status = app.recv(
        "GIMBAL_MANAGER_STATUS", 0.5, where=lambda m: m.primary_control_sysid == GCS[0]
    )
    assert (status.primary_control_sysid, status.primary_control_compid) == GCS
    assert vehicle.truth().gimbal_control == GimbalControl(255, 190, 0, 0)
    assert app.command(pitchyaw, 0, 0, NAN, NAN, 0, 0, 154).result == mavlink.MAV_RESULT_DENIED
    station.send(
        mavlink.MAVLink_gimbal_manager_set_pitchyaw_message(
            1, 1, 0, 154, rad(-10), rad(-5), NAN, NAN
        )
    )
    assert _settled(vehicle, -10.0, -5.0)
    # another gimbal's id is not ours
    assert station.command(pitchyaw, 0, 0, NAN, NAN, 0, 0, 155).result == mavlink.MAV_RESULT_DENIED


def test_set_attitude_quaternion_and_yaw_lock(wire: tuple) -> None:
    vehicle, app, _ = wire
    app.command(mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 1, 195, 1, 195, 0, 0, 154)
    heading = _deg(vehicle.truth().pose.yaw_rad)
    flags = mavlink.GIMBAL_MANAGER_FLAGS_YAW_LOCK | mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME
    q = list(quaternion_from_pitch_yaw(rad(-60.0), rad(heading + 40.0)))
    app.send(
        mavlink.MAVLink_gimbal_manager_set_attitude_message(1, 1, flags, 154, q, NAN, NAN, NAN)
    )
    assert _settled(vehicle, -60.0, 40.0)

    def reported_yaw_deg(m: Any) -> float:
        return _deg(pitch_yaw_from_quaternion(tuple(m.q))[1])

    # in the earth frame, from North (older statuses still queued may show the slew)
    s = app.recv(
        "GIMBAL_DEVICE_ATTITUDE_STATUS",
        where=lambda m: (
            m.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
            and abs(reported_yaw_deg(m) - (heading + 40.0)) < 0.1
        ),
    )
    assert s.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_LOCK
    assert not s.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    # angular rates alone (quaternion NaN): y is pitch, z yaw
    nan4 = [NAN] * 4
    app.send(mavlink.MAVLink_gimbal_manager_set_attitude_message(1, 1, 0, 154, nan4, 0, rad(20), 0))
    assert vehicle.wait_for(lambda t: t.gimbal.pitch_deg > -45.0, 2.0) is not None
    assert not vehicle.truth().gimbal.yaw_lock


def test_sim_gimbal_fail_silences_and_freezes_the_device(wire: tuple) -> None:
    vehicle, app, station = wire
    app.command(mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1, -1, 0, 0, 154)
    raw = encode_param_value(1, True)
    station.send(
        mavlink.MAVLink_param_set_message(1, 1, b"SIM_GIMBAL_FAIL", raw, MAV_PARAM_TYPE_INT32)
    )
    station.recv("PARAM_VALUE", where=lambda m: m.param_id == "SIM_GIMBAL_FAIL")
    # Whatever the device sent before the failure took hold (the physics step takes the
    # parameter in; a loaded machine delays both) is read and dropped first.
    time.sleep(0.3)
    with contextlib.suppress(AssertionError):
        app.recv("NO_SUCH_MESSAGE", 0.2)
    with pytest.raises(AssertionError):
        app.recv("GIMBAL_DEVICE_ATTITUDE_STATUS", 0.5)
    pitch = vehicle.truth().gimbal.pitch_deg
    assert app.command(mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -80, 0).result == 0
    time.sleep(0.5)
    assert vehicle.truth().gimbal.pitch_deg == pytest.approx(pitch)
    station.send(
        mavlink.MAVLink_param_set_message(
            1, 1, b"SIM_GIMBAL_FAIL", encode_param_value(0, True), MAV_PARAM_TYPE_INT32
        )
    )
    assert app.recv("GIMBAL_DEVICE_ATTITUDE_STATUS", 1.0) is not None


def test_without_a_gimbal_nothing_changes() -> None:
    vehicle = SimVehicle(api_port=free_udp_port())
    assert vehicle.gimbal is None and vehicle.truth().gimbal is None
    assert "SIM_GIMBAL_FAIL" not in vehicle.params.names
    assert not any(s.name.startswith("GIMBAL") for s in vehicle.stream_stats())


def _scenario(gimbal: Any = None) -> Any:
    """walking_person, with a ``gimbal`` section as the scenario files give one."""
    from types import SimpleNamespace

    from sim.scenario import SCENARIO_DIR, load_scenario

    s = load_scenario(SCENARIO_DIR / "walking_person.yaml")
    return SimpleNamespace(
        seed=s.seed, vehicle=s.vehicle, wind=s.wind, camera=s.camera, gimbal=gimbal
    )


def test_from_scenario_carries_the_gimbal_the_scenario_or_the_caller_asks_for() -> None:
    from types import SimpleNamespace

    port = free_udp_port()
    assert SimVehicle.from_scenario(_scenario(), api_port=port).gimbal is None
    plain = SimVehicle.from_scenario(_scenario(), api_port=port, gimbal=True)
    assert plain.config.gimbal == GimbalConfig(enabled=True)
    assert "SIM_GIMBAL_FAIL" in plain.params.names
    spec = SimpleNamespace(
        pitch_min_deg=-80.0,
        pitch_max_deg=20.0,
        yaw_limit_deg=120.0,
        slew_rate_deg_s=60.0,
        lag_time_constant_s=0.1,
        attitude_rate_hz=10.0,
    )
    scenario = _scenario(spec)
    ardupilot = AutopilotConfig(autopilot="ardupilot")
    from_file = SimVehicle.from_scenario(scenario, api_port=port, config=ardupilot)
    g = from_file.config.gimbal
    assert from_file.config.autopilot == "ardupilot" and g.enabled
    assert (g.pitch_min_deg, g.pitch_max_deg, g.yaw_min_deg, g.yaw_max_deg) == (-80, 20, -120, 120)
    assert (g.slew_rate_deg_s, g.lag_time_constant_s, g.attitude_status_rate_hz) == (60, 0.1, 10)
    assert g.start_pitch_deg == -scenario.camera.pitch_down_deg
    start = from_file.truth().gimbal
    assert start is not None and start.pitch_deg == pytest.approx(g.start_pitch_deg)
    assert SimVehicle.from_scenario(scenario, api_port=port, gimbal=False).gimbal is None
    given = SimVehicle.from_scenario(
        scenario, api_port=port, gimbal=GimbalConfig(slew_rate_deg_s=30)
    )
    assert given.config.gimbal == GimbalConfig(enabled=True, slew_rate_deg_s=30)
