"""Values extracted from a flight log: tracks, modes, armed intervals, setpoints, damage."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

__all__ = [
    "ArmedInterval",
    "AttitudeTrack",
    "FlightLog",
    "GlobalTrack",
    "LocalTrack",
    "LogDamage",
    "LogError",
    "LogFormat",
    "ModeChange",
    "Setpoint",
]


class LogError(Exception):
    """A log cannot be read at all: the file is missing or its format is unknown."""


class LogFormat(str, Enum):
    """The container format of a flight log."""

    TLOG = "tlog"
    ULOG = "ulog"


@dataclass(frozen=True)
class LogDamage:
    """What a reader had to skip. All zero for an intact log.

    ``bad_bytes``: bytes skipped while resynchronising on the next valid record.
    ``bad_crc``: frames whose checksum did not match (dropped).
    ``undecodable``: frames with a valid layout that could not be decoded (unknown
    message id or bad payload).
    ``truncated_tail_bytes``: bytes of an incomplete record at the end of the file.
    ``timestamp_jumps``: records whose timestamp was an isolated outlier (given the
    previous record's time) or jumped backwards.
    ``time_gaps``: forward jumps in time confirmed by the following records (the
    recording paused); informational, not damage.
    ``dropouts`` / ``dropout_s``: logger dropouts recorded in a ULog (the logger lost data).
    ``corrupt``: the underlying parser flagged the file as corrupt.
    """

    bad_bytes: int = 0
    bad_crc: int = 0
    undecodable: int = 0
    truncated_tail_bytes: int = 0
    timestamp_jumps: int = 0
    time_gaps: int = 0
    dropouts: int = 0
    dropout_s: float = 0.0
    corrupt: bool = False

    @property
    def any(self) -> bool:
        """True when the reader found any damage (gaps and logger dropouts excluded)."""
        return bool(
            self.bad_bytes
            or self.bad_crc
            or self.undecodable
            or self.truncated_tail_bytes
            or self.timestamp_jumps
            or self.corrupt
        )


@dataclass(frozen=True)
class ModeChange:
    """The vehicle entered ``mode`` at ``t_s`` (seconds since the start of the log)."""

    t_s: float
    mode: str


@dataclass(frozen=True)
class ArmedInterval:
    """The vehicle was armed from ``start_s`` to ``end_s`` (seconds since the log start).

    ``end_s`` is the last sample still armed when the log ends armed.
    """

    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        """Length of the interval."""
        return self.end_s - self.start_s


@dataclass(frozen=True)
class Setpoint:
    """A position/velocity setpoint seen in the log.

    ``frame`` names the coordinate frame (a MAV_FRAME name, or ``"LOCAL_NED"`` for a PX4
    trajectory setpoint). ``position`` is (x, y, z) in metres for local frames and
    (lat_deg, lon_deg, alt_m) for global frames; components the setpoint ignores are NaN.
    ``system_id`` is the sender's MAVLink system id (0 when the log does not say).
    """

    t_s: float
    source: str
    frame: str
    type_mask: int
    position: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    yaw_rate_rad_s: float
    system_id: int


@dataclass(frozen=True, eq=False)
class GlobalTrack:
    """Geodetic position and NED velocity over time (arrays of equal length)."""

    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_msl_m: np.ndarray
    relative_alt_m: np.ndarray
    vel_north_m_s: np.ndarray
    vel_east_m_s: np.ndarray
    vel_down_m_s: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)


@dataclass(frozen=True, eq=False)
class LocalTrack:
    """Local NED position and velocity over time (arrays of equal length)."""

    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    down_m: np.ndarray
    vel_north_m_s: np.ndarray
    vel_east_m_s: np.ndarray
    vel_down_m_s: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)


@dataclass(frozen=True, eq=False)
class AttitudeTrack:
    """Euler attitude over time, degrees."""

    t_s: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)


def _finite_range(values: np.ndarray) -> tuple[float, float] | None:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    return float(finite.min()), float(finite.max())


@dataclass(frozen=True, eq=False)
class FlightLog:
    """Everything extracted from one flight log.

    Times in tracks, modes, armed intervals and setpoints are seconds since
    ``start_time_s``, the first record's timestamp. ``time_base`` says what that is:
    ``"unix"`` (a tlog's wall clock) or ``"boot"`` (a ULog's PX4 clock: time since boot on
    hardware; some SITL setups run it on the wall clock).
    """

    path: Path
    format: LogFormat
    vehicle_type: str
    autopilot: str
    system_id: int | None
    message_counts: Mapping[str, int]
    start_time_s: float
    end_time_s: float
    time_base: str
    global_track: GlobalTrack | None
    local_track: LocalTrack | None
    attitude_track: AttitudeTrack | None
    modes: tuple[ModeChange, ...]
    armed_intervals: tuple[ArmedInterval, ...]
    setpoints: tuple[Setpoint, ...]
    damage: LogDamage = field(default_factory=LogDamage)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last record."""
        return self.end_time_s - self.start_time_s

    @property
    def message_total(self) -> int:
        """Number of records decoded."""
        return int(sum(self.message_counts.values()))

    @property
    def modes_seen(self) -> tuple[str, ...]:
        """Distinct mode names in the order they first appeared."""
        return tuple(dict.fromkeys(change.mode for change in self.modes))

    @property
    def relative_alt_range_m(self) -> tuple[float, float] | None:
        """(min, max) height above home: from the global track, else from local NED."""
        if self.global_track is not None and len(self.global_track):
            return _finite_range(self.global_track.relative_alt_m)
        if self.local_track is not None and len(self.local_track):
            return _finite_range(-self.local_track.down_m)
        return None

    @property
    def max_horizontal_speed_m_s(self) -> float | None:
        """Largest horizontal speed in the track (global track first, then local)."""
        for track in (self.global_track, self.local_track):
            if track is not None and len(track):
                speed = np.hypot(track.vel_north_m_s, track.vel_east_m_s)
                speed = speed[np.isfinite(speed)]
                if speed.size:
                    return float(speed.max())
        return None

    @property
    def ever_armed(self) -> bool:
        """True when any armed interval was seen."""
        return bool(self.armed_intervals)
