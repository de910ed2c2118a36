"""Flight logs from elsewhere: MAVLink ``.tlog`` (pymavlink) and PX4 ULog (pyulog).

``read_flight_log(path)`` picks the reader from the extension. Readers never raise on
corrupt data; damage is counted in ``FlightLog.damage``. ``LogError`` is raised only for
a missing file or an unknown format.
"""

from __future__ import annotations

from pathlib import Path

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
from follow.logs.tlog import read_tlog
from follow.logs.ulog import read_ulog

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
    "nav_state_name",
    "read_flight_log",
    "read_tlog",
    "read_ulog",
]

_TLOG_SUFFIXES = {".tlog"}
_ULOG_SUFFIXES = {".ulg", ".ulog"}


def read_flight_log(path: str | Path) -> FlightLog:
    """Read a ``.tlog`` or ``.ulg`` file, chosen by its extension."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if suffix in _TLOG_SUFFIXES:
        return read_tlog(path)
    if suffix in _ULOG_SUFFIXES:
        return read_ulog(path)
    raise LogError(f"{path}: unknown log format {suffix!r} (expected .tlog, .ulg or .ulog)")
