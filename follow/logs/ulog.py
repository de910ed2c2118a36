"""Read a PX4 ULog (``.ulg``) into a FlightLog with pyulog."""

from __future__ import annotations

import itertools
import math
import struct
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pyulog import ULog
from pyulog.core import ULogException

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
from follow.logs.px4_modes import nav_state_name
from follow.logs.tlog import enum_name

__all__ = ["read_ulog", "timestamp_outliers", "ulog_truncated_tail_bytes"]

ULOG_MAGIC = b"ULog\x01\x12\x35"
_HEADER_LEN = 16
_MSG_HEADER = struct.Struct("<HB")
_T = TypeVar("_T")
_ARMING_STATE_ARMED = 2  # the same value in old and new vehicle_status definitions


def ulog_truncated_tail_bytes(data: bytes) -> int:
    """Bytes of an incomplete last message, found by walking the ULog message framing.

    Returns 0 for a complete file, and also when the framing is lost before the end
    (corruption, which pyulog reports separately).
    """
    pos = _HEADER_LEN
    n = len(data)
    while pos + _MSG_HEADER.size <= n:
        size, msg_type = _MSG_HEADER.unpack_from(data, pos)
        if msg_type == 0 or size == 0:
            return 0
        end = pos + _MSG_HEADER.size + size
        if end > n:
            return n - pos
        pos = end
    return n - pos


def _field(data: dict[str, np.ndarray], *names: str) -> np.ndarray | None:
    for name in names:
        if name in data:
            return np.asarray(data[name], dtype=np.float64)
    return None


def _or_nan(values: np.ndarray | None, size: int) -> np.ndarray:
    return values if values is not None else np.full(size, math.nan)


# A topic's timestamps never go backwards; a sample that steps back more than this, or
# forward more than the second figure and then back, is a corrupt timestamp.
_BACK_US = 1_000_000
_FORWARD_US = 60_000_000
# Topics logged to the end finish within this of each other; a later end is corrupt.
_END_AGREEMENT_US = 1_000_000


def timestamp_outliers(t_us: np.ndarray) -> np.ndarray:
    """Mask of isolated corrupt timestamps in one topic's (monotonic) timestamp array."""
    t = np.asarray(t_us, dtype=np.float64)  # uint64 with a flipped top bit stays positive
    bad = np.zeros(t.size, dtype=bool)
    if t.size < 2:
        return bad
    step = np.diff(t)
    d_prev = np.concatenate(([0], step))
    d_next = np.concatenate((step, [0]))
    high = (d_prev > _FORWARD_US) & (d_next < -_BACK_US)
    low = (d_prev < -_BACK_US) & (d_next > _BACK_US)
    bad |= high | low
    bad[0] |= bool(d_next[0] < -_BACK_US)
    bad[-1] |= bool(d_prev[-1] > _FORWARD_US or d_prev[-1] < -_BACK_US)
    return bad


class _Topics:
    """The first instance of each topic, as dicts of arrays, corrupt timestamps removed."""

    def __init__(self, ulog: ULog) -> None:
        self.by_name: dict[str, dict[str, np.ndarray]] = {}
        self.counts: Counter[str] = Counter()
        self.timestamp_outliers = 0
        self.malformed = 0
        ends: list[float] = []
        for dataset in ulog.data_list:
            data = dataset.data
            if "timestamp" not in data:
                self.malformed += 1  # a corrupt format definition
                continue
            bad = timestamp_outliers(data["timestamp"])
            if bad.any():
                self.timestamp_outliers += int(bad.sum())
                data = {name: values[~bad] for name, values in data.items()}
            size = len(data["timestamp"])
            self.counts[dataset.name] += size
            if size:
                ends.append(float(np.max(np.asarray(data["timestamp"], dtype=np.float64))))
            if dataset.multi_id == 0:
                self.by_name[dataset.name] = data

        self.last_us = max(_agreed_end(ends), float(ulog.start_timestamp))

    def get(self, name: str) -> dict[str, np.ndarray] | None:
        return self.by_name.get(name)


def _agreed_end(ends: list[float]) -> float:
    """The latest topic end that another topic's end confirms (the only one if alone)."""
    ordered = sorted(ends, reverse=True)
    for latest, runner_up in itertools.pairwise(ordered):
        if latest - runner_up <= _END_AGREEMENT_US:
            return latest
    return ordered[-1] if ordered else 0.0


def _global_track(topics: _Topics, t0_us: int) -> GlobalTrack | None:
    gpos = topics.get("vehicle_global_position")
    if gpos is None or len(gpos["timestamp"]) == 0:
        return None
    t_s = (np.asarray(gpos["timestamp"], dtype=np.float64) - t0_us) * 1e-6
    alt = np.asarray(gpos["alt"], dtype=np.float64)
    home = topics.get("home_position")
    has_home = home is not None and len(home["alt"]) > 0
    home_alt = float(np.median(home["alt"])) if home is not None and has_home else float(alt[0])
    size = t_s.size
    return GlobalTrack(
        t_s=t_s,
        lat_deg=np.asarray(gpos["lat"], dtype=np.float64),
        lon_deg=np.asarray(gpos["lon"], dtype=np.float64),
        alt_msl_m=alt,
        relative_alt_m=alt - home_alt,
        vel_north_m_s=_or_nan(_field(gpos, "vel_n"), size),
        vel_east_m_s=_or_nan(_field(gpos, "vel_e"), size),
        vel_down_m_s=_or_nan(_field(gpos, "vel_d"), size),
    )


def _local_track(topics: _Topics, t0_us: int) -> LocalTrack | None:
    lpos = topics.get("vehicle_local_position")
    if lpos is None or len(lpos["timestamp"]) == 0:
        return None
    t_s = (np.asarray(lpos["timestamp"], dtype=np.float64) - t0_us) * 1e-6
    size = t_s.size
    return LocalTrack(
        t_s=t_s,
        north_m=_or_nan(_field(lpos, "x"), size),
        east_m=_or_nan(_field(lpos, "y"), size),
        down_m=_or_nan(_field(lpos, "z"), size),
        vel_north_m_s=_or_nan(_field(lpos, "vx"), size),
        vel_east_m_s=_or_nan(_field(lpos, "vy"), size),
        vel_down_m_s=_or_nan(_field(lpos, "vz"), size),
    )


def _attitude_track(topics: _Topics, t0_us: int) -> AttitudeTrack | None:
    att = topics.get("vehicle_attitude")
    if att is None or "q[0]" not in att or len(att["timestamp"]) == 0:
        return None
    w, x, y, z = (np.asarray(att[f"q[{i}]"], dtype=np.float64) for i in range(4))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return AttitudeTrack(
        t_s=(np.asarray(att["timestamp"], dtype=np.float64) - t0_us) * 1e-6,
        roll_deg=np.degrees(roll),
        pitch_deg=np.degrees(pitch),
        yaw_deg=np.degrees(yaw),
    )


def _modes_and_armed(
    topics: _Topics, t0_us: int, t_end_s: float
) -> tuple[tuple[ModeChange, ...], tuple[ArmedInterval, ...]]:
    status = topics.get("vehicle_status")
    if status is None:
        return (), ()
    t_s = (np.asarray(status["timestamp"], dtype=np.float64) - t0_us) * 1e-6
    modes: list[ModeChange] = []
    for t, nav_state in zip(t_s, status["nav_state"], strict=True):
        name = nav_state_name(int(nav_state))
        if not modes or modes[-1].mode != name:
            modes.append(ModeChange(float(t), name))
    armed: list[ArmedInterval] = []
    since: float | None = None
    for t, state in zip(t_s, status["arming_state"], strict=True):
        if int(state) == _ARMING_STATE_ARMED and since is None:
            since = float(t)
        elif int(state) != _ARMING_STATE_ARMED and since is not None:
            armed.append(ArmedInterval(since, float(t)))
            since = None
    if since is not None:
        armed.append(ArmedInterval(since, t_end_s))
    return tuple(modes), tuple(armed)


def _setpoints(topics: _Topics, t0_us: int) -> tuple[Setpoint, ...]:
    sp = topics.get("trajectory_setpoint")
    if sp is None:
        return ()
    size = len(sp["timestamp"])
    pos = [_or_nan(_field(sp, f"position[{i}]", "xyz"[i]), size) for i in range(3)]
    vel = [_or_nan(_field(sp, f"velocity[{i}]", "v" + "xyz"[i]), size) for i in range(3)]
    yaw_rate = _or_nan(_field(sp, "yawspeed"), size)
    t_s = (np.asarray(sp["timestamp"], dtype=np.float64) - t0_us) * 1e-6
    return tuple(
        Setpoint(
            t_s=float(t_s[i]),
            source="trajectory_setpoint",
            frame="LOCAL_NED",
            type_mask=0,
            position=(float(pos[0][i]), float(pos[1][i]), float(pos[2][i])),
            velocity_m_s=(float(vel[0][i]), float(vel[1][i]), float(vel[2][i])),
            yaw_rate_rad_s=float(yaw_rate[i]),
            system_id=0,
        )
        for i in range(size)
    )


def _vehicle_type(topics: _Topics, ulog: ULog) -> str:
    status = topics.get("vehicle_status")
    if status is not None and "system_type" in status and len(status["system_type"]):
        return enum_name("MAV_TYPE", int(status["system_type"][-1]))
    mav_type = ulog.initial_parameters.get("MAV_TYPE")
    return enum_name("MAV_TYPE", int(mav_type)) if mav_type is not None else "UNKNOWN"


def _parse(path: Path) -> Any:
    # pyulog prints corruption notices on stdout; callers that need a clean stdout
    # (``follow log-info``) redirect it. No redirect here: it would be process-wide.
    return ULog(str(path))


def read_ulog(path: str | Path) -> FlightLog:
    """Read a PX4 ULog: counts by topic, time span, tracks, nav states, armed, setpoints.

    Corruption and truncation are read past as far as pyulog allows and counted in
    ``damage``; only a missing file or a file that is not a ULog raises ``LogError``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"{path}: cannot read ULog: {exc.strerror or exc}") from exc
    if not data.startswith(ULOG_MAGIC):
        raise LogError(f"{path}: not a ULog (bad magic bytes)")
    tail = ulog_truncated_tail_bytes(data)
    try:
        ulog = _parse(path)
    except ULogException as exc:
        raise LogError(f"{path}: not a readable ULog: {exc}") from exc
    except (struct.error, ValueError, IndexError, KeyError, TypeError, UnicodeDecodeError):
        return _empty(path, tail)
    topics = _Topics(ulog)
    # Times are relative to the logger's start; a few samples written at start-up carry
    # earlier timestamps and so get slightly negative times.
    t0_us = int(ulog.start_timestamp)
    end_s = max(topics.last_us - t0_us, 0.0) * 1e-6
    malformed = topics.malformed

    def guarded(extract: Callable[[], _T], empty: _T) -> _T:
        # A corrupt definition can leave a topic without the fields it should have.
        nonlocal malformed
        try:
            return extract()
        except (KeyError, ValueError, IndexError, TypeError):
            malformed += 1
            return empty

    no_modes: tuple[tuple[ModeChange, ...], tuple[ArmedInterval, ...]] = ((), ())
    modes, armed = guarded(lambda: _modes_and_armed(topics, t0_us, end_s), no_modes)
    global_track = guarded(lambda: _global_track(topics, t0_us), None)
    local_track = guarded(lambda: _local_track(topics, t0_us), None)
    attitude_track = guarded(lambda: _attitude_track(topics, t0_us), None)
    no_setpoints: tuple[Setpoint, ...] = ()
    setpoints = guarded(lambda: _setpoints(topics, t0_us), no_setpoints)
    vehicle_type = guarded(lambda: _vehicle_type(topics, ulog), "UNKNOWN")
    dropouts = list(ulog.dropouts)
    return FlightLog(
        path=path,
        format=LogFormat.ULOG,
        vehicle_type=vehicle_type,
        autopilot=str(ulog.msg_info_dict.get("sys_name", "PX4")),
        system_id=None,
        message_counts=dict(topics.counts),
        start_time_s=t0_us * 1e-6,
        end_time_s=t0_us * 1e-6 + end_s,
        time_base="boot",
        global_track=global_track,
        local_track=local_track,
        attitude_track=attitude_track,
        modes=modes,
        armed_intervals=armed,
        setpoints=setpoints,
        damage=LogDamage(
            undecodable=malformed,
            truncated_tail_bytes=tail,
            timestamp_jumps=topics.timestamp_outliers,
            dropouts=len(dropouts),
            dropout_s=sum(d.duration for d in dropouts) * 1e-3,
            corrupt=bool(ulog.file_corruption) or malformed > 0,
        ),
    )


def _empty(path: Path, tail: int) -> FlightLog:
    """What is left of a ULog whose definitions could not be parsed."""
    return FlightLog(
        path=path,
        format=LogFormat.ULOG,
        vehicle_type="UNKNOWN",
        autopilot="PX4",
        system_id=None,
        message_counts={},
        start_time_s=0.0,
        end_time_s=0.0,
        time_base="boot",
        global_track=None,
        local_track=None,
        attitude_track=None,
        modes=(),
        armed_intervals=(),
        setpoints=(),
        damage=LogDamage(truncated_tail_bytes=tail, corrupt=True),
    )
