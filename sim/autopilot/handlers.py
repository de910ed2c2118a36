"""What the sim autopilot does with each MAVLink message it receives.

With a gimbal, the autopilot is its gimbal manager (MAVLink Gimbal Protocol v2) and the
gimbal device answers as its own component (154): see ``sim.autopilot.gimbal``.
"""

from __future__ import annotations

import logging
import math
import time
from typing import TYPE_CHECKING, Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot.ardupilot import DATA_STREAM_GROUPS, ArduCopterCommander, CopterMode
from sim.autopilot.commander import MavResult, OffboardSetpoint
from sim.autopilot.gimbal import pitch_yaw_from_quaternion
from sim.autopilot.modes import Px4Mode
from sim.autopilot.params import ParamError
from sim.autopilot.telemetry import (
    GIMBAL_DEVICE_COMPID,
    GIMBAL_DEVICE_ID,
    GIMBAL_MESSAGE_IDS,
    MESSAGE_IDS,
    autopilot_version,
)
from sim.autopilot.telemetry import build_message as build_stream_message

if TYPE_CHECKING:
    import threading

    from sim.autopilot.commander import Commander
    from sim.autopilot.config import AutopilotConfig
    from sim.autopilot.gimbal import Gimbal, GimbalControl
    from sim.autopilot.link import MavlinkUdpLink
    from sim.autopilot.params import ParamStore
    from sim.autopilot.scheduler import PeriodicScheduler
    from sim.autopilot.telemetry import Snapshot


class HandledVehicle(Protocol):
    """What the handlers use of the vehicle (``sim.autopilot.vehicle.SimVehicle``)."""

    config: AutopilotConfig
    commander: Commander
    params: ParamStore
    scheduler: PeriodicScheduler
    lock: threading.RLock
    uid: int
    gimbal: Gimbal | None
    gimbal_control: GimbalControl

    def snapshot(self) -> Snapshot: ...

    def gimbal_device_message(self, message: Any, link_name: str) -> Any: ...

    def gimbal_failed(self) -> bool: ...

    def record_command(
        self, link: str, source_system: int, command: int, params: Any, result: int
    ) -> None: ...

    def record_setpoint(self, msg: Any) -> None: ...


__all__ = ["HandledVehicle", "MessageHandler"]

_LOG = logging.getLogger(__name__)

_FORCE_MAGIC = 21196
_STREAM_BY_ID = {msg_id: name for name, msg_id in MESSAGE_IDS.items()}
_FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
_FRAME_LOCAL_OFFSET_NED = mavlink.MAV_FRAME_LOCAL_OFFSET_NED
_FRAME_BODY_NED = mavlink.MAV_FRAME_BODY_NED
_FRAME_BODY_OFFSET_NED = mavlink.MAV_FRAME_BODY_OFFSET_NED
_IGNORE_POSITION = 0b111
_IGNORE_VELOCITY = 0b111 << 3
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11
_GIMBAL_COMMANDS = frozenset(
    {mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE}
)
_GIMBAL_MANAGER_MESSAGES = frozenset(
    {
        GIMBAL_MESSAGE_IDS["GIMBAL_MANAGER_INFORMATION"],
        GIMBAL_MESSAGE_IDS["GIMBAL_MANAGER_STATUS"],
    }
)
_GIMBAL_NAME_BY_ID = {msg_id: name for name, msg_id in GIMBAL_MESSAGE_IDS.items()}


def _for_us(msg: Any) -> bool:
    return getattr(msg, "target_system", 0) in (0, 1) and getattr(msg, "target_component", 0) in (
        0,
        1,
    )


def _for_gimbal_device(msg: Any) -> bool:
    return getattr(msg, "target_system", 0) in (0, 1) and (
        getattr(msg, "target_component", 0) == GIMBAL_DEVICE_COMPID
    )


def _for_our_gimbal(device_id: float) -> bool:
    """A gimbal manager command's device id names ours (0 or NaN: all gimbals)."""
    return not math.isfinite(device_id) or int(device_id) in (0, GIMBAL_DEVICE_ID)


def _set(value: float) -> float | None:
    """A gimbal setpoint value, None where NaN means "not set"."""
    return None if math.isnan(value) else float(value)


def _radians(value_deg: float) -> float | None:
    return None if math.isnan(value_deg) else math.radians(value_deg)


def _yaw_lock(flags: int) -> bool:
    """Whether GIMBAL_MANAGER_FLAGS put yaw in the earth frame (lock) or the vehicle's.

    The frame flags decide; without them (older senders) YAW_LOCK does.
    """
    if flags & mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME:
        return True
    if flags & mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME:
        return False
    return bool(flags & mavlink.GIMBAL_MANAGER_FLAGS_YAW_LOCK)


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


class MessageHandler:
    """Dispatches received messages to the commander, parameters and streams."""

    def __init__(self, vehicle: HandledVehicle) -> None:
        self._vehicle = vehicle
        self._ardupilot = vehicle.config.autopilot == "ardupilot"
        self.ignored_setpoints = 0
        self.ignored_gimbal_setpoints = 0  # from a sender not in primary control

    def handle(self, msg: Any, link: MavlinkUdpLink) -> None:
        """Handle one message received on ``link`` (answers go back on the same link)."""
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._setpoint(msg)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, link)
        elif kind == "PARAM_REQUEST_READ":
            self._param_read(msg, link)
        elif kind == "PARAM_REQUEST_LIST":
            self._param_list(msg, link)
        elif kind == "PARAM_SET":
            self._param_set(msg, link)
        elif kind == "REQUEST_DATA_STREAM" and self._ardupilot:
            self._data_stream(msg)
        elif kind in ("GIMBAL_MANAGER_SET_ATTITUDE", "GIMBAL_MANAGER_SET_PITCHYAW"):
            self._gimbal_setpoint(msg)
        elif kind == "PING":
            if msg.target_system == 0:
                link.send(
                    mavlink.MAVLink_ping_message(
                        msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
                    )
                )
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            link.send(mavlink.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))

    # -- offboard setpoints ---------------------------------------------------------------

    def _setpoint(self, msg: Any) -> None:
        if not _for_us(msg):
            return
        v = self._vehicle
        v.record_setpoint(msg)
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        if frame not in (
            _FRAME_LOCAL_NED,
            _FRAME_LOCAL_OFFSET_NED,
            _FRAME_BODY_NED,
            _FRAME_BODY_OFFSET_NED,
        ):
            self.ignored_setpoints += 1
            return
        yaw_rad = None if mask & _IGNORE_YAW else float(msg.yaw)
        yaw_rate = None if mask & _IGNORE_YAW_RATE else float(msg.yaw_rate)
        with v.lock:
            current_yaw = v.commander.vehicle.state().yaw_rad
            body = frame in (_FRAME_BODY_NED, _FRAME_BODY_OFFSET_NED)
            if not mask & _IGNORE_VELOCITY:
                vx, vy, vz = float(msg.vx), float(msg.vy), float(msg.vz)
                if body:  # PX4 rotates body setpoints by yaw only (heading frame)
                    c, s = math.cos(current_yaw), math.sin(current_yaw)
                    vx, vy = c * vx - s * vy, s * vx + c * vy
                sp = OffboardSetpoint(vx, vy, vz, yaw_rate_rad_s=yaw_rate, yaw_rad=yaw_rad)
            elif not mask & _IGNORE_POSITION and not body:
                sp = OffboardSetpoint(
                    yaw_rate_rad_s=yaw_rate,
                    yaw_rad=yaw_rad,
                    north_m=float(msg.x),
                    east_m=float(msg.y),
                    down_m=float(msg.z),
                )
            else:
                self.ignored_setpoints += 1
                return
            if not all(
                math.isfinite(x) for x in (sp.vel_north_m_s, sp.vel_east_m_s, sp.vel_down_m_s)
            ):
                self.ignored_setpoints += 1
                return
            v.commander.on_setpoint(sp)

    # -- commands -------------------------------------------------------------------------

    def _command(self, msg: Any, link: MavlinkUdpLink) -> None:
        v = self._vehicle
        if v.gimbal is not None and _for_gimbal_device(msg):
            self._gimbal_device_command(msg, link)
            return
        if not _for_us(msg):
            return
        if msg.get_type() == "COMMAND_INT":
            p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z]
        else:
            p = [
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                msg.param5,
                msg.param6,
                msg.param7,
            ]
        command = int(msg.command)
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        control_before = v.gimbal_control
        try:
            if v.gimbal is not None and command in _GIMBAL_COMMANDS:
                result, follow_up = self._gimbal_command(command, p, sender)
            else:
                result, follow_up = self._run_command(command, p)
        except (ValueError, OverflowError) as exc:
            _LOG.warning("command %d with bad parameters %s: %s", command, p, exc)
            result, follow_up = MavResult.DENIED, None
        _LOG.debug("%s command %d %s -> %s", link.name, command, p, result.name)
        v.record_command(link.name, sender[0], command, p, int(result))
        link.send(mavlink.MAVLink_command_ack_message(command, int(result), 0, 0, *sender))
        if follow_up is not None:
            link.send(follow_up)
        if v.gimbal_control != control_before:  # a change of control is told at once
            v.scheduler.run_now("GIMBAL_MANAGER_STATUS")

    def _run_command(self, command: int, p: list[float]) -> tuple[MavResult, Any]:
        if self._ardupilot:
            answer = self._run_ardupilot_command(command, p)
            if answer is not None:
                return answer
        return self._run_common_command(command, p)

    def _run_ardupilot_command(self, command: int, p: list[float]) -> tuple[MavResult, Any] | None:
        """ArduCopter's own reading of a command, or None where it reads as PX4's."""
        v = self._vehicle
        c = v.commander
        assert isinstance(c, ArduCopterCommander)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:  # param 7: metres above home
            with v.lock:
                return c.takeoff(p[6] if math.isfinite(p[6]) else None), None
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            with v.lock:
                return c.set_copter_mode(CopterMode.RTL), None
        if command == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            with v.lock:
                return c.set_copter_mode(CopterMode.LOITER), None
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            try:
                mode = CopterMode(int(p[1])) if int(p[0]) & 1 else None
            except ValueError:
                mode = None
            if mode is None:
                return MavResult.FAILED, None
            with v.lock:
                return c.set_copter_mode(mode), None
        if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(p[1]) and p[1] > 0.0:
                v.params.set("WPNAV_SPEED", p[1] * 100.0)
                return MavResult.ACCEPTED, None
            return MavResult.FAILED, None
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(p[0]) == 242:
            with v.lock:
                healthy = c.health_ok
            if not healthy:  # no home yet: accepted, nothing sent
                return MavResult.ACCEPTED, None
        return None

    def _data_stream(self, msg: Any) -> None:
        """REQUEST_DATA_STREAM: a group's rate (ArduPilot's legacy stream requests)."""
        if not _for_us(msg):
            return
        names = DATA_STREAM_GROUPS.get(int(msg.req_stream_id), ())
        rate = float(msg.req_message_rate) if int(msg.start_stop) else 0.0
        for name in names:
            self._vehicle.scheduler.set_rate(name, max(0.0, min(rate, 50.0)))

    def _run_common_command(self, command: int, p: list[float]) -> tuple[MavResult, Any]:
        v = self._vehicle
        c = v.commander
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            force = int(p[1]) == _FORCE_MAGIC if math.isfinite(p[1]) else False
            with v.lock:
                return (c.arm(force) if p[0] > 0.5 else c.disarm(force)), None
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            with v.lock:
                alt = None
                if math.isfinite(p[6]):
                    alt = p[6] - (v.config.home_alt_amsl_m - c.home_ned_m[2])
                return c.takeoff(alt), None
        if command == mavlink.MAV_CMD_NAV_LAND:
            with v.lock:
                return c.land(), None
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            with v.lock:
                return c.set_mode(Px4Mode.RTL), None
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            mode = Px4Mode.from_main_sub(int(p[1]), int(p[2])) if int(p[0]) & 1 else None
            if mode is None:
                return MavResult.DENIED, None
            with v.lock:
                return c.set_mode(mode), None
        if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(p[1]) and p[1] > 0.0:
                v.params.set("MPC_XY_CRUISE", p[1])
                return MavResult.ACCEPTED, None
            return MavResult.DENIED, None
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(int(p[0]), p[1]), None
        if command == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = _STREAM_BY_ID.get(int(p[0]))
            if name is None:
                return MavResult.DENIED, None
            rate = v.scheduler.rate(name)
            interval = int(1e6 / rate) if rate > 0 else -1
            return MavResult.ACCEPTED, mavlink.MAVLink_message_interval_message(int(p[0]), interval)
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(int(p[0]))
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return MavResult.ACCEPTED, autopilot_version(v.uid, v.config.autopilot)
        return MavResult.UNSUPPORTED, None

    def _set_interval(self, msg_id: int, interval_us: float) -> MavResult:
        name = _STREAM_BY_ID.get(msg_id)
        if name is None:
            return MavResult.DENIED
        if interval_us == 0 or not math.isfinite(interval_us):
            rate = self._vehicle.config.stream_rate_hz(name)
        elif interval_us < 0:
            rate = 0.0
        else:
            rate = min(1e6 / interval_us, 500.0)
        self._vehicle.scheduler.set_rate(name, rate)
        return MavResult.ACCEPTED

    def _request_message(self, msg_id: int) -> tuple[MavResult, Any]:
        v = self._vehicle
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return MavResult.ACCEPTED, autopilot_version(v.uid, v.config.autopilot)
        if v.gimbal is not None and msg_id in _GIMBAL_MANAGER_MESSAGES:
            return MavResult.ACCEPTED, build_stream_message(
                _GIMBAL_NAME_BY_ID[msg_id], v.snapshot()
            )
        name = _STREAM_BY_ID.get(msg_id)
        if name is None:
            return MavResult.UNSUPPORTED, None
        message = build_stream_message(name, v.snapshot())
        if message is None:
            return MavResult.TEMPORARILY_REJECTED, None
        return MavResult.ACCEPTED, message

    # -- gimbal manager and device ---------------------------------------------------------

    def _gimbal_command(
        self, command: int, p: list[float], sender: tuple[int, int]
    ) -> tuple[MavResult, Any]:
        """DO_GIMBAL_MANAGER_CONFIGURE (anyone may) or _PITCHYAW (the primary controller)."""
        v = self._vehicle
        assert v.gimbal is not None
        if not _for_our_gimbal(p[6]):
            return MavResult.DENIED, None
        if command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            with v.lock:
                v.gimbal_control = v.gimbal_control.configured(sender, (p[0], p[1]), (p[2], p[3]))
            return MavResult.ACCEPTED, None
        # MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: degrees and deg/s, NaN unset; param 5 flags.
        flags = int(p[4]) if math.isfinite(p[4]) else 0
        with v.lock:
            if not v.gimbal_control.is_primary(*sender):
                return MavResult.DENIED, None
            v.gimbal.command(
                pitch_rad=_radians(p[0]),
                yaw_rad=_radians(p[1]),
                pitch_rate_rad_s=_radians(p[2]),
                yaw_rate_rad_s=_radians(p[3]),
                yaw_lock=_yaw_lock(flags),
            )
        return MavResult.ACCEPTED, None

    def _gimbal_setpoint(self, msg: Any) -> None:
        """GIMBAL_MANAGER_SET_ATTITUDE or _SET_PITCHYAW: acted on from the primary
        controller only, others ignored (as the protocol asks of a manager)."""
        v = self._vehicle
        if v.gimbal is None or not _for_us(msg) or not _for_our_gimbal(msg.gimbal_device_id):
            return
        if msg.get_type() == "GIMBAL_MANAGER_SET_PITCHYAW":
            pitch, yaw = _set(msg.pitch), _set(msg.yaw)
            pitch_rate, yaw_rate = _set(msg.pitch_rate), _set(msg.yaw_rate)
        else:  # a quaternion (NaN: none) and angular velocities (y: pitch, z: yaw)
            q = tuple(float(c) for c in msg.q)
            pitch = yaw = None
            if all(math.isfinite(c) for c in q) and any(q):
                pitch, yaw = pitch_yaw_from_quaternion((q[0], q[1], q[2], q[3]))
            pitch_rate, yaw_rate = _set(msg.angular_velocity_y), _set(msg.angular_velocity_z)
        with v.lock:
            if not v.gimbal_control.is_primary(msg.get_srcSystem(), msg.get_srcComponent()):
                self.ignored_gimbal_setpoints += 1
                return
            v.gimbal.command(pitch, yaw, pitch_rate, yaw_rate, yaw_lock=_yaw_lock(int(msg.flags)))

    def _gimbal_device_command(self, msg: Any, link: MavlinkUdpLink) -> None:
        """A command to the gimbal device itself, answered by the device (component 154):
        REQUEST_MESSAGE for GIMBAL_DEVICE_INFORMATION or _ATTITUDE_STATUS, others are
        UNSUPPORTED; a failed device answers nothing. Not in the autopilot's command log."""
        v = self._vehicle
        if v.gimbal_failed():
            return
        command = int(msg.command)
        result, follow_up = MavResult.UNSUPPORTED, None
        requested = int(msg.param1) if math.isfinite(msg.param1) else -1
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE and requested in (
            GIMBAL_MESSAGE_IDS["GIMBAL_DEVICE_INFORMATION"],
            GIMBAL_MESSAGE_IDS["GIMBAL_DEVICE_ATTITUDE_STATUS"],
        ):
            follow_up = build_stream_message(_GIMBAL_NAME_BY_ID[requested], v.snapshot())
            result = MavResult.ACCEPTED
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        ack = mavlink.MAVLink_command_ack_message(command, int(result), 0, 0, *sender)
        link.send(v.gimbal_device_message(ack, link.name))
        if follow_up is not None:
            link.send(v.gimbal_device_message(follow_up, link.name))

    # -- parameters -----------------------------------------------------------------------

    def _param_value(self, name: str) -> Any:
        from sim.autopilot.params import encode_param_value

        store = self._vehicle.params
        spec = store.spec(name)
        value = store.get(name)  # ArduPilot casts integers to float; PX4 copies their bytes
        return mavlink.MAVLink_param_value_message(
            name.encode("ascii"),
            value if self._ardupilot else encode_param_value(value, spec.is_int),
            spec.mav_type,
            len(store),
            store.index(name),
        )

    def _param_read(self, msg: Any, link: MavlinkUdpLink) -> None:
        if not _for_us(msg):
            return
        store = self._vehicle.params
        try:
            name = (
                store.name_at(int(msg.param_index))
                if msg.param_index >= 0
                else _param_name(msg.param_id)
            )
            link.send(self._param_value(name))
        except ParamError as exc:
            _LOG.info("PARAM_REQUEST_READ: %s", exc)

    def _param_list(self, msg: Any, link: MavlinkUdpLink) -> None:
        if not _for_us(msg):
            return
        for name in self._vehicle.params.names:
            link.send(self._param_value(name))

    def _param_set(self, msg: Any, link: MavlinkUdpLink) -> None:
        from sim.autopilot.params import decode_param_value

        if not _for_us(msg):
            return
        store = self._vehicle.params
        name = _param_name(msg.param_id)
        try:
            spec = store.spec(name)
            raw = float(msg.param_value)
            store.set(
                name, raw if self._ardupilot else decode_param_value(raw, int(msg.param_type))
            )
        except ParamError as exc:
            _LOG.info("PARAM_SET: %s", exc)
            return
        _LOG.debug("PARAM_SET %s (%s)", name, "int" if spec.is_int else "float")
        link.send(self._param_value(name))
