"""The sim gimbal through the real MAVSDK core's Gimbal plugin, in both personalities.

Each test has its own vehicle (gimbal on, a GCS link), MAVSDK session and ports. A
pymavlink ground station on the GCS link plays the second controller.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Iterator
from typing import Any

import pytest
from mavsdk.asyncio.plugins.gimbal import (
    ControlMode,
    GimbalAsync,
    GimbalError,
    GimbalMode,
    SendMode,
)
from pymavlink import mavutil

from sim.autopilot import (
    AutopilotConfig,
    GimbalAttitude,
    GimbalConfig,
    GimbalControl,
    SimVehicle,
)
from sim.autopilot.params import MAV_PARAM_TYPE_INT32, encode_param_value
from tests.sim.mavsdk_helpers import MavsdkSession, first_matching, free_udp_port, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

GCS_IDS = (255, 190)
ANGLE_TOL_DEG = 0.5


class Rig:
    """A vehicle with a gimbal, a MAVSDK session with its Gimbal plugin, and a GCS."""

    def __init__(self, autopilot: str) -> None:
        self.autopilot = autopilot
        self.api_port, self.gcs_port = free_udp_port(), free_udp_port()
        config = AutopilotConfig(
            autopilot=autopilot, boot_health_delay_s=0.5, gimbal=GimbalConfig(enabled=True)
        )
        self.vehicle = SimVehicle(api_port=self.api_port, gcs_port=self.gcs_port, config=config)
        self.loop = asyncio.new_event_loop()
        self.session: MavsdkSession | None = None
        self.gimbal: GimbalAsync | None = None
        self.gimbal_id = 0
        self.list_s = math.inf  # from the plugin's creation to the gimbal in its list
        self.gcs: Any = None

    def run(self, coro: Any, timeout_s: float = 20.0) -> Any:
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout_s))

    async def connect(self) -> None:
        self.session = await MavsdkSession.connect(self.api_port)
        self.gimbal = GimbalAsync(self.session.system)
        t0 = time.monotonic()
        found = await first_matching(
            self.gimbal.subscribe_gimbal_list(), lambda gl: bool(gl.gimbals), 10.0
        )
        self.list_s = time.monotonic() - t0
        self.items = found.gimbals
        self.gimbal_id = found.gimbals[0].gimbal_id

    @property
    def g(self) -> GimbalAsync:
        assert self.gimbal is not None
        return self.gimbal

    async def control(self, predicate: Any, timeout_s: float = 3.0) -> Any:
        return await first_matching(self.g.subscribe_control_status(), predicate, timeout_s)

    async def attitude(self, predicate: Any, timeout_s: float = 3.0) -> Any:
        return await first_matching(self.g.subscribe_attitude(), predicate, timeout_s)

    def gimbal_truth(self) -> GimbalAttitude:
        attitude = self.vehicle.truth().gimbal
        assert attitude is not None
        return attitude

    def settled(self, pitch_deg: float, yaw_deg: float, timeout_s: float = 3.0) -> Any:
        def near(t: Any) -> bool:
            return (
                abs(t.gimbal.pitch_deg - pitch_deg) < 0.05
                and abs(t.gimbal.yaw_deg - yaw_deg) < 0.05
            )

        return self.vehicle.wait_for(near, timeout_s)

    # -- the ground station (pymavlink, blocking: run it in a thread) -------------------

    def _gcs_link(self) -> Any:
        if self.gcs is None:
            self.gcs = mavutil.mavlink_connection(
                f"udpin:127.0.0.1:{self.gcs_port}",
                source_system=GCS_IDS[0],
                source_component=GCS_IDS[1],
            )
            self.gcs.wait_heartbeat(timeout=5)
        return self.gcs

    def _gcs_command(self, command: int, *params: float) -> int:
        gcs = self._gcs_link()
        p = (list(params) + [0.0] * 7)[:7]
        gcs.mav.command_long_send(1, 1, command, 0, *p)
        ack = gcs.recv_match(
            type="COMMAND_ACK",
            blocking=True,
            timeout=3,
            condition=f"COMMAND_ACK.command=={command}",
        )
        assert ack is not None, f"no ack for command {command}"
        return int(ack.result)

    async def gcs_command(self, command: int, *params: float) -> int:
        return await asyncio.to_thread(self._gcs_command, command, *params)

    def _gcs_param(self, name: str, value: int) -> None:
        gcs = self._gcs_link()
        raw = float(value) if self.autopilot == "ardupilot" else encode_param_value(value, True)
        for _ in range(3):  # UDP: said thrice
            gcs.mav.param_set_send(1, 1, name.encode(), raw, MAV_PARAM_TYPE_INT32)

    async def gcs_param(self, name: str, value: int) -> None:
        await asyncio.to_thread(self._gcs_param, name, value)

    def close(self) -> None:
        if self.gimbal is not None:
            self.gimbal.destroy()
        if self.session is not None:
            self.session.destroy()
        if self.gcs is not None:
            self.gcs.close()
        self.vehicle.stop()
        self.loop.close()


@pytest.fixture(params=["px4", "ardupilot"])
def rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    r = Rig(request.param)
    r.vehicle.start()
    try:
        r.run(r.connect())
        yield r
    finally:
        r.close()


def test_the_gimbal_appears_in_the_list(rig: Rig) -> None:
    assert len(rig.items) == 1
    item = rig.items[0]
    assert item.gimbal_id == 1  # MAVSDK's own numbering, not the device id
    assert (item.gimbal_manager_component_id, item.gimbal_device_id) == (1, 154)
    assert (item.vendor_name, item.model_name) == ("siamfollow", "sim 2-axis gimbal")
    assert rig.list_s < 5.0


def test_take_control_then_set_angles_once_and_the_attitude_matches_the_truth(rig: Rig) -> None:
    async def flow() -> tuple[Any, Any]:
        await rig.g.take_control(rig.gimbal_id, ControlMode.PRIMARY)
        status = await rig.control(lambda c: c.control_mode == ControlMode.PRIMARY)
        await rig.g.set_angles(
            rig.gimbal_id, 0.0, -45.0, 30.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE
        )
        assert await asyncio.to_thread(rig.settled, -45.0, 30.0) is not None
        attitude = await rig.attitude(
            lambda a: (
                abs(a.euler_angle_forward.pitch_deg + 45.0) < ANGLE_TOL_DEG
                and abs(a.euler_angle_forward.yaw_deg - 30.0) < ANGLE_TOL_DEG
            )
        )
        return status, attitude

    status, attitude = rig.run(flow())
    truth = rig.vehicle.truth()
    assert truth.gimbal is not None
    # the control status shows MAVSDK itself, as the vehicle's manager records it
    ids = (status.sysid_primary_control, status.compid_primary_control)
    assert truth.gimbal_control is not None
    assert ids == (truth.gimbal_control.primary_sysid, truth.gimbal_control.primary_compid)
    assert ids[0] > 0 and ids[1] > 0
    assert attitude.gimbal_id == rig.gimbal_id
    forward = attitude.euler_angle_forward
    assert forward.pitch_deg == pytest.approx(truth.gimbal.pitch_deg, abs=ANGLE_TOL_DEG)
    assert forward.yaw_deg == pytest.approx(truth.gimbal.yaw_deg, abs=ANGLE_TOL_DEG)
    assert forward.roll_deg == pytest.approx(0.0, abs=1e-3)
    if rig.autopilot == "px4":  # MAVSDK turns it to North with the ATTITUDE stream's yaw
        north = math.degrees(truth.gimbal.yaw_ned_rad)
        assert attitude.euler_angle_north.yaw_deg == pytest.approx(north, abs=ANGLE_TOL_DEG)


def test_angles_streamed_yaw_lock_and_rates_that_time_out(rig: Rig) -> None:
    gid = rig.gimbal_id

    async def flow() -> None:
        await rig.g.take_control(gid, ControlMode.PRIMARY)
        await rig.g.set_angles(gid, 0.0, -10.0, -20.0, GimbalMode.YAW_FOLLOW, SendMode.STREAM)
        assert await asyncio.to_thread(rig.settled, -10.0, -20.0) is not None
        # yaw lock: an absolute yaw, reported in the earth frame
        await rig.g.set_angles(gid, 0.0, -30.0, 90.0, GimbalMode.YAW_LOCK, SendMode.ONCE)
        locked = await rig.attitude(
            lambda a: (
                abs(a.euler_angle_north.yaw_deg - 90.0) < ANGLE_TOL_DEG
                and abs(a.euler_angle_north.pitch_deg + 30.0) < ANGLE_TOL_DEG
            )
        )
        truth = rig.gimbal_truth()
        assert truth.yaw_lock
        assert math.degrees(truth.yaw_ned_rad) == pytest.approx(90.0, abs=ANGLE_TOL_DEG)
        assert locked.euler_angle_north.yaw_deg == pytest.approx(90.0, abs=ANGLE_TOL_DEG)
        # rates once (a command): they run for the 1 s rate timeout, then stop
        start = rig.gimbal_truth()
        await rig.g.set_angular_rates(gid, 0.0, 10.0, 20.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
        await asyncio.sleep(2.0)
        moved = rig.gimbal_truth()
        assert not moved.yaw_lock
        assert moved.pitch_deg - start.pitch_deg == pytest.approx(10.0, abs=1.5)
        assert moved.yaw_deg - start.yaw_deg == pytest.approx(20.0, abs=2.0)
        assert abs(moved.pitch_rate_rad_s) < 1e-3 and abs(moved.yaw_rate_rad_s) < 1e-3
        # rates streamed (a message each call): pitch down while they keep coming
        for _ in range(6):
            await rig.g.set_angular_rates(
                gid, 0.0, -20.0, 0.0, GimbalMode.YAW_FOLLOW, SendMode.STREAM
            )
            await asyncio.sleep(0.25)
        turning = rig.gimbal_truth()
        assert math.degrees(turning.pitch_rate_rad_s) == pytest.approx(-20.0, abs=3.0)
        assert turning.pitch_deg < moved.pitch_deg - 20.0

    rig.run(flow())


def test_a_ground_station_takes_primary_control_and_the_app_yields(rig: Rig) -> None:
    gid = rig.gimbal_id
    configure = mavutil.mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
    pitchyaw = mavutil.mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW

    async def flow() -> None:
        await rig.g.take_control(gid, ControlMode.PRIMARY)
        mine = await rig.control(lambda c: c.control_mode == ControlMode.PRIMARY)
        # the station takes primary control for itself (-2), leaving secondary (-1)
        assert await rig.gcs_command(configure, -2, -2, -1, -1, 0, 0, 154) == 0
        status = await rig.control(lambda c: c.sysid_primary_control == GCS_IDS[0], 2.0)
        assert (status.sysid_primary_control, status.compid_primary_control) == GCS_IDS
        # MAVSDK took secondary control as well with take_control: it shows SECONDARY
        assert status.control_mode == ControlMode.SECONDARY
        assert (status.sysid_secondary_control, status.compid_secondary_control) == (
            mine.sysid_primary_control,
            mine.compid_primary_control,
        )
        truth = rig.vehicle.truth()
        assert truth.gimbal_control == GimbalControl(
            *GCS_IDS, mine.sysid_primary_control, mine.compid_primary_control
        )
        with pytest.raises(GimbalError):  # the manager denies the app's command now
            await rig.g.set_angles(gid, 0.0, -60.0, 0.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
        assert await rig.gcs_command(pitchyaw, -5.0, 10.0, math.nan, math.nan, 0, 0, 154) == 0
        assert await asyncio.to_thread(rig.settled, -5.0, 10.0) is not None
        # the station hands back (-3: release if in control); the app takes it again
        assert await rig.gcs_command(configure, -3, -3, -1, -1, 0, 0, 154) == 0
        await rig.g.take_control(gid, ControlMode.PRIMARY)
        await rig.control(lambda c: c.control_mode == ControlMode.PRIMARY)
        await rig.g.release_control(gid)
        released = await rig.control(lambda c: c.control_mode == ControlMode.NONE)
        assert released.sysid_primary_control == 0 and released.sysid_secondary_control == 0
        assert rig.vehicle.truth().gimbal_control == GimbalControl()

    rig.run(flow())


def test_sim_gimbal_fail_stops_the_attitude_reports_and_the_motion(rig: Rig) -> None:
    gid = rig.gimbal_id

    async def flow() -> None:
        await rig.g.take_control(gid, ControlMode.PRIMARY)
        await rig.attitude(lambda _: True)
        await rig.gcs_param("SIM_GIMBAL_FAIL", 1)
        assert await wait_until(lambda: rig.vehicle.params.get_int("SIM_GIMBAL_FAIL") == 1, 2.0)
        await asyncio.sleep(0.3)
        before = await rig.g.get_attitude(gid)
        pitch = rig.gimbal_truth().pitch_deg
        await rig.g.set_angles(gid, 0.0, -80.0, 0.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
        await asyncio.sleep(1.0)
        after = await rig.g.get_attitude(gid)
        assert after.timestamp_us == before.timestamp_us  # no report since
        assert rig.gimbal_truth().pitch_deg == pytest.approx(pitch)
        await rig.gcs_param("SIM_GIMBAL_FAIL", 0)
        await rig.attitude(lambda a: a.timestamp_us > after.timestamp_us)
        assert await asyncio.to_thread(rig.settled, -80.0, 0.0) is not None

    rig.run(flow())
