"""Telemetry snapshots from a flight log from elsewhere (``follow.logs.FlightLog``), at any
time: position, velocity and attitude interpolated, the mode and armed state held."""

from __future__ import annotations

import bisect
import math

import numpy as np

from follow.core.types import FlightMode, Telemetry
from follow.logs import FlightLog

__all__ = ["LogTelemetry", "flight_mode_of"]

_EARTH_RADIUS_M = 6_378_137.0
_IN_AIR_HEIGHT_M = 0.5

# PX4 names (mavutil) map to themselves; ArduPilot's to the closest app mode. GUIDED is
# the mode a companion commands in, as OFFBOARD on PX4.
_MODE_ALIASES = {
    "LOITER": FlightMode.HOLD, "POSHOLD": FlightMode.HOLD, "BRAKE": FlightMode.HOLD,
    "QLOITER": FlightMode.HOLD, "QHOVER": FlightMode.ALTCTL, "AUTO_LOITER": FlightMode.HOLD,
    "GUIDED": FlightMode.OFFBOARD, "GUIDED_NOGPS": FlightMode.OFFBOARD,
    "RTL": FlightMode.RETURN_TO_LAUNCH, "QRTL": FlightMode.RETURN_TO_LAUNCH,
    "SMART_RTL": FlightMode.RETURN_TO_LAUNCH, "AUTO_RTL": FlightMode.RETURN_TO_LAUNCH,
    "LAND": FlightMode.LAND, "QLAND": FlightMode.LAND, "AUTO_LAND": FlightMode.LAND,
    "AUTO": FlightMode.MISSION, "AUTO_MISSION": FlightMode.MISSION, "CIRCLE": FlightMode.MISSION,
    "STABILIZE": FlightMode.STABILIZED, "QSTABILIZE": FlightMode.STABILIZED,
    "ALT_HOLD": FlightMode.ALTCTL, "AUTO_TAKEOFF": FlightMode.TAKEOFF,
}  # fmt: skip


def flight_mode_of(name: str) -> FlightMode:
    """The app's ``FlightMode`` for a mode name found in a log (UNKNOWN if none fits)."""
    upper = name.upper()
    if upper in _MODE_ALIASES:
        return _MODE_ALIASES[upper]
    try:
        return FlightMode(upper)
    except ValueError:
        return FlightMode.UNKNOWN


def _interp(t: float, ts: np.ndarray, values: np.ndarray) -> float:
    return float(np.interp(t, ts, values)) if ts.size else math.nan


class LogTelemetry:
    """``at(t_log_s)``: the vehicle as the log knew it ``t_log_s`` after its start."""

    def __init__(self, log: FlightLog) -> None:
        self.log = log
        local, glob = log.local_track, log.global_track
        if local is not None and len(local):
            self._t = local.t_s
            self._n, self._e, self._d = local.north_m, local.east_m, local.down_m
            self._vn, self._ve, self._vd = (
                local.vel_north_m_s,
                local.vel_east_m_s,
                local.vel_down_m_s,
            )
        elif glob is not None and len(glob):
            lat0, lon0 = float(glob.lat_deg[0]), float(glob.lon_deg[0])
            self._t = glob.t_s
            self._n = np.radians(glob.lat_deg - lat0) * _EARTH_RADIUS_M
            self._e = (
                np.radians(glob.lon_deg - lon0) * _EARTH_RADIUS_M * math.cos(math.radians(lat0))
            )
            self._d = -glob.relative_alt_m
            self._vn, self._ve, self._vd = glob.vel_north_m_s, glob.vel_east_m_s, glob.vel_down_m_s
        else:
            self._t = np.zeros(0)
            self._n = self._e = self._d = self._vn = self._ve = self._vd = np.zeros(0)
        att = log.attitude_track
        if att is not None and len(att):
            self._ta = att.t_s
            self._roll, self._pitch = att.roll_deg, att.pitch_deg
            self._yaw_unwrapped = np.degrees(np.unwrap(np.radians(att.yaw_deg)))
        else:
            self._ta = np.zeros(0)
            self._roll = self._pitch = self._yaw_unwrapped = np.zeros(0)
        self._mode_t = [m.t_s for m in log.modes]
        self._modes = [flight_mode_of(m.mode) for m in log.modes]

    @property
    def has_position(self) -> bool:
        """Whether the log holds a position track at all."""
        return bool(self._t.size)

    def covers(self, t_log_s: float) -> bool:
        """True when ``t_log_s`` lies within the position track."""
        return bool(self._t.size) and float(self._t[0]) <= t_log_s <= float(self._t[-1])

    def at(self, t_log_s: float, t_s: float) -> Telemetry:
        """The snapshot at log time ``t_log_s``, stamped ``t_s`` (the replay's clock)."""
        i = bisect.bisect_right(self._mode_t, t_log_s) - 1
        mode = self._modes[i] if i >= 0 else FlightMode.UNKNOWN
        armed = any(a.start_s <= t_log_s <= a.end_s for a in self.log.armed_intervals)
        down = _interp(t_log_s, self._t, self._d)
        yaw = _interp(t_log_s, self._ta, self._yaw_unwrapped)
        yaw = (yaw + 180.0) % 360.0 - 180.0 if math.isfinite(yaw) else math.nan
        return Telemetry(
            t_s=t_s,
            north_m=_interp(t_log_s, self._t, self._n),
            east_m=_interp(t_log_s, self._t, self._e),
            down_m=down,
            vel_north_m_s=_interp(t_log_s, self._t, self._vn),
            vel_east_m_s=_interp(t_log_s, self._t, self._ve),
            vel_down_m_s=_interp(t_log_s, self._t, self._vd),
            roll_deg=_interp(t_log_s, self._ta, self._roll),
            pitch_deg=_interp(t_log_s, self._ta, self._pitch),
            yaw_deg=yaw,
            relative_altitude_m=-down,
            battery_remaining_pct=-1.0,  # not read from the log: not judged
            flight_mode=mode,
            armed=armed,
            in_air=armed and math.isfinite(down) and -down > _IN_AIR_HEIGHT_M,
            health_ok=True,
            connected=self.covers(t_log_s),
            t_position_s=t_s,
            t_attitude_s=t_s,
        )
