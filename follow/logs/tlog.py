"""Read a MAVLink ``.tlog`` (MAVProxy, QGroundControl, Mission Planner) into a FlightLog."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil

from follow.logs.model import (
    ArmedInterval,
    AttitudeTrack,
    FlightLog,
    GlobalTrack,
    LocalTrack,
    LogDamage,
    LogError,
    LogFormat,
    ModeChange,
    Setpoint,
)
from follow.logs.tlog_frames import TlogRecord, scan_tlog_bytes

__all__ = ["enum_name", "read_tlog"]

_MAV = mavutil.mavlink
_ARMED_FLAG = _MAV.MAV_MODE_FLAG_SAFETY_ARMED
_NOT_A_VEHICLE_TYPES = {_MAV.MAV_TYPE_GCS, _MAV.MAV_TYPE_ONBOARD_CONTROLLER}
_SETPOINT_TYPES = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT")


def enum_name(enum: str, value: int) -> str:
    """The MAVLink enum entry name without its prefix (``MAV_TYPE_QUADROTOR`` -> ``QUADROTOR``)."""
    entry = _MAV.enums.get(enum, {}).get(value)
    if entry is None:
        return f"{enum}_{value}"
    name = str(entry.name)
    prefix = enum + "_"
    return name[len(prefix) :] if name.startswith(prefix) else name


def _vehicle_source(records: tuple[TlogRecord, ...]) -> tuple[int, int] | None:
    """(system id, component id) of the autopilot: the most frequent vehicle heartbeat."""
    sources: Counter[tuple[int, int]] = Counter()
    for record in records:
        msg = record.message
        if (
            msg.get_type() == "HEARTBEAT"
            and msg.autopilot != _MAV.MAV_AUTOPILOT_INVALID
            and msg.type not in _NOT_A_VEHICLE_TYPES
        ):
            sources[(msg.get_srcSystem(), msg.get_srcComponent())] += 1
    return sources.most_common(1)[0][0] if sources else None


def _masked(value: float, mask: int, bit: int) -> float:
    return math.nan if mask & bit else float(value)


def _setpoint(msg: Any, t_s: float) -> Setpoint:
    mask = int(msg.type_mask)
    if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
        position = (msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt))
    else:
        position = (float(msg.x), float(msg.y), float(msg.z))
    return Setpoint(
        t_s=t_s,
        source=msg.get_type(),
        frame=enum_name("MAV_FRAME", int(msg.coordinate_frame)),
        type_mask=mask,
        position=(
            _masked(position[0], mask, 1),
            _masked(position[1], mask, 2),
            _masked(position[2], mask, 4),
        ),
        velocity_m_s=(
            _masked(msg.vx, mask, 8),
            _masked(msg.vy, mask, 16),
            _masked(msg.vz, mask, 32),
        ),
        yaw_rate_rad_s=_masked(msg.yaw_rate, mask, 2048),
        system_id=int(msg.get_srcSystem()),
    )


class _Extractor:
    """Accumulates the per-message facts of one vehicle."""

    def __init__(self, vehicle: tuple[int, int] | None, start_s: float) -> None:
        self.vehicle = vehicle
        self.start_s = start_s
        self.global_rows: list[tuple[float, ...]] = []
        self.local_rows: list[tuple[float, ...]] = []
        self.attitude_rows: list[tuple[float, ...]] = []
        self.modes: list[ModeChange] = []
        self.armed: list[ArmedInterval] = []
        self.armed_since: float | None = None
        self.last_armed_t = 0.0
        self.setpoints: list[Setpoint] = []
        self.vehicle_type = "UNKNOWN"
        self.autopilot = "UNKNOWN"

    def from_vehicle(self, msg: Any) -> bool:
        return self.vehicle is not None and msg.get_srcSystem() == self.vehicle[0]

    def heartbeat(self, msg: Any, t_s: float) -> None:
        if self.vehicle != (msg.get_srcSystem(), msg.get_srcComponent()):
            return
        self.vehicle_type = enum_name("MAV_TYPE", int(msg.type))
        self.autopilot = enum_name("MAV_AUTOPILOT", int(msg.autopilot))
        mode = str(mavutil.mode_string_v10(msg))
        if not self.modes or self.modes[-1].mode != mode:
            self.modes.append(ModeChange(t_s, mode))
        if msg.base_mode & _ARMED_FLAG:
            if self.armed_since is None:
                self.armed_since = t_s
            self.last_armed_t = t_s
        elif self.armed_since is not None:
            self.armed.append(ArmedInterval(self.armed_since, t_s))
            self.armed_since = None

    def add(self, record: TlogRecord) -> None:
        msg = record.message
        kind = msg.get_type()
        t_s = record.t_unix_s - self.start_s
        if kind == "HEARTBEAT":
            self.heartbeat(msg, t_s)
        elif kind in _SETPOINT_TYPES:
            self.setpoints.append(_setpoint(msg, t_s))
        elif not self.from_vehicle(msg):
            return
        elif kind == "GLOBAL_POSITION_INT":
            self.global_rows.append(
                (t_s, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, msg.relative_alt * 1e-3,
                 msg.vx * 1e-2, msg.vy * 1e-2, msg.vz * 1e-2)
            )  # fmt: skip
        elif kind == "LOCAL_POSITION_NED":
            self.local_rows.append((t_s, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
        elif kind == "ATTITUDE":
            self.attitude_rows.append(
                (t_s, math.degrees(msg.roll), math.degrees(msg.pitch), math.degrees(msg.yaw))
            )

    def finish_armed(self) -> tuple[ArmedInterval, ...]:
        if self.armed_since is not None:
            self.armed.append(ArmedInterval(self.armed_since, self.last_armed_t))
            self.armed_since = None
        return tuple(self.armed)


def _columns(rows: list[tuple[float, ...]], width: int) -> list[np.ndarray]:
    array = np.asarray(rows, dtype=np.float64).reshape(-1, width)
    return [array[:, i].copy() for i in range(width)]


def read_tlog(path: str | Path) -> FlightLog:
    """Read a ``.tlog``: counts, time span, tracks, modes, armed intervals, setpoints, damage.

    Corrupt or truncated data is skipped and counted in ``damage``; only a missing or
    unreadable file raises ``LogError``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"{path}: cannot read tlog: {exc.strerror or exc}") from exc
    scan = scan_tlog_bytes(data)
    records = scan.records
    start_s = records[0].t_unix_s if records else 0.0
    end_s = max((r.t_unix_s for r in records), default=start_s)
    vehicle = _vehicle_source(records)
    extractor = _Extractor(vehicle, start_s)
    counts: Counter[str] = Counter()
    for record in records:
        counts[record.message.get_type()] += 1
        extractor.add(record)
    global_track = (
        GlobalTrack(*_columns(extractor.global_rows, 8)) if extractor.global_rows else None
    )
    local_track = LocalTrack(*_columns(extractor.local_rows, 7)) if extractor.local_rows else None
    attitude_track = (
        AttitudeTrack(*_columns(extractor.attitude_rows, 4)) if extractor.attitude_rows else None
    )
    return FlightLog(
        path=path,
        format=LogFormat.TLOG,
        vehicle_type=extractor.vehicle_type,
        autopilot=extractor.autopilot,
        system_id=vehicle[0] if vehicle else None,
        message_counts=dict(counts),
        start_time_s=start_s,
        end_time_s=end_s,
        time_base="unix",
        global_track=global_track,
        local_track=local_track,
        attitude_track=attitude_track,
        modes=tuple(extractor.modes),
        armed_intervals=extractor.finish_armed(),
        setpoints=tuple(extractor.setpoints),
        damage=LogDamage(
            bad_bytes=scan.bad_bytes,
            bad_crc=scan.bad_crc,
            undecodable=scan.undecodable,
            truncated_tail_bytes=scan.truncated_tail_bytes,
            timestamp_jumps=scan.timestamp_jumps,
            time_gaps=scan.time_gaps,
        ),
    )
