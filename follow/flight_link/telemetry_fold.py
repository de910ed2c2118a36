"""Fold MAVSDK telemetry stream items into one ``follow.core.types.Telemetry`` snapshot.

Each ``on_*`` method takes one item of a MAVSDK telemetry stream (read by attribute
name only, so tests can pass plain namespaces) and the monotonic receive time.
Non-finite numbers are ignored (MAVSDK reports NaN for fields it has not seen), so
the snapshot keeps the last finite value. Position and attitude are what the safety
checks judge: an item of theirs with a non-finite value is not fresh (its time is not
stamped) and names the stream in ``Telemetry.invalid`` until a finite item comes.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from typing import Any

from follow.core.types import FlightMode, Telemetry

__all__ = ["TelemetryFold", "flight_mode_from_mavsdk"]


def flight_mode_from_mavsdk(mode: Any) -> FlightMode:
    """Map a MAVSDK ``FlightMode`` (by its name) to ours; unknown names give UNKNOWN."""
    name = getattr(mode, "name", str(mode))
    try:
        return FlightMode[name]
    except KeyError:
        return FlightMode.UNKNOWN


class TelemetryFold:
    """The latest value of every stream, and when each last changed.

    Thread-safe: the streams update it on the event loop while other threads (the sim
    camera, a watchdog) take snapshots.
    """

    def __init__(self) -> None:
        self._values: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._invalid: set[str] = set()  # judged streams whose newest item was not finite
        self._t_s = 0.0
        self._lock = threading.Lock()

    def _set(self, now_s: float, **values: Any) -> None:
        with self._lock:
            for name, value in values.items():
                if isinstance(value, float) and not math.isfinite(value):
                    continue
                self._values[name] = value
            self._t_s = max(self._t_s, now_s)

    @property
    def last_update_s(self) -> float:
        """Monotonic time of the last item of any stream (0 before the first)."""
        with self._lock:
            return self._t_s

    def stream_counts(self) -> dict[str, int]:
        """How many items each judged stream (``position``, ``attitude``) has delivered."""
        with self._lock:
            return dict(self._counts)

    def _judged(self, stream: str, now_s: float, stamp: str, **values: float) -> None:
        """Set a judged stream's values; stamp its time only when all are finite."""
        finite = all(math.isfinite(v) for v in values.values())
        with self._lock:
            self._counts[stream] = self._counts.get(stream, 0) + 1
            (self._invalid.discard if finite else self._invalid.add)(stream)
        # The finite fields update either way; the stream's time only when all are finite.
        self._set(now_s, **values, **({stamp: now_s} if finite else {}))

    def on_position_velocity_ned(self, item: Any, now_s: float) -> None:
        """LOCAL_POSITION_NED: position and velocity in the local NED frame."""
        p, v = item.position, item.velocity
        self._judged(
            "position",
            now_s,
            "t_position_s",
            north_m=float(p.north_m),
            east_m=float(p.east_m),
            down_m=float(p.down_m),
            vel_north_m_s=float(v.north_m_s),
            vel_east_m_s=float(v.east_m_s),
            vel_down_m_s=float(v.down_m_s),
        )

    def on_attitude_euler(self, item: Any, now_s: float) -> None:
        """ATTITUDE as roll, pitch, yaw in degrees."""
        self._judged(
            "attitude",
            now_s,
            "t_attitude_s",
            roll_deg=float(item.roll_deg),
            pitch_deg=float(item.pitch_deg),
            yaw_deg=float(item.yaw_deg),
        )

    def on_position(self, item: Any, now_s: float) -> None:
        """GLOBAL_POSITION_INT: latitude, longitude, altitudes."""
        self._set(
            now_s,
            latitude_deg=float(item.latitude_deg),
            longitude_deg=float(item.longitude_deg),
            absolute_altitude_m=float(item.absolute_altitude_m),
            relative_altitude_m=float(item.relative_altitude_m),
        )

    def on_altitude(self, item: Any, now_s: float) -> None:
        """ALTITUDE: the relative altitude, where the vehicle sends it."""
        self._set(now_s, relative_altitude_m=float(item.altitude_relative_m))

    def on_home(self, item: Any, now_s: float) -> None:
        """HOME_POSITION."""
        lat, lon = float(item.latitude_deg), float(item.longitude_deg)
        values: dict[str, Any] = {
            "home_latitude_deg": lat,
            "home_longitude_deg": lon,
            "home_absolute_altitude_m": float(item.absolute_altitude_m),
        }
        if math.isfinite(lat) and math.isfinite(lon):
            values["home_valid"] = True
        self._set(now_s, **values)

    def on_battery(self, item: Any, now_s: float) -> None:
        """BATTERY_STATUS / SYS_STATUS battery fields."""
        self._set(
            now_s,
            battery_remaining_pct=float(item.remaining_percent),
            battery_voltage_v=float(item.voltage_v),
        )

    def on_flight_mode(self, item: Any, now_s: float) -> None:
        """The autopilot's flight mode."""
        self._set(now_s, flight_mode=flight_mode_from_mavsdk(item))

    def on_in_air(self, item: Any, now_s: float) -> None:
        """In-air flag (from EXTENDED_SYS_STATE)."""
        self._set(now_s, in_air=bool(item))

    def on_armed(self, item: Any, now_s: float) -> None:
        """Armed flag (from HEARTBEAT)."""
        self._set(now_s, armed=bool(item))

    def on_health(self, item: Any, now_s: float) -> None:
        """Sensor health: OK when MAVSDK's ``health_all_ok`` conditions all hold."""
        ok = all(
            bool(getattr(item, name))
            for name in (
                "is_gyrometer_calibration_ok",
                "is_accelerometer_calibration_ok",
                "is_magnetometer_calibration_ok",
                "is_local_position_ok",
                "is_global_position_ok",
                "is_home_position_ok",
            )
        )
        self._set(now_s, health_ok=ok)

    def on_autopilot(self, autopilot: str) -> None:
        """Which autopilot the heartbeat names ("px4", "ardupilot")."""
        with self._lock:
            self._values["autopilot"] = autopilot

    def on_copter_heartbeat(self, mode: FlightMode, mode_name: str, armed: bool,
                            now_s: float) -> None:  # fmt: skip
        """An ArduCopter heartbeat: its mode (read by the link, not MAVSDK) and armed flag."""
        self._set(now_s, flight_mode=mode, autopilot_mode=mode_name, armed=armed)

    def on_autopilot_health(self, ok: bool, now_s: float) -> None:
        """Health as the link judged the autopilot's own reports (ArduPilot)."""
        self._set(now_s, health_ok=bool(ok))

    def on_link_conflict(self, conflict: str) -> None:
        """A second autopilot on the link (see ``follow.flight_link.sources``)."""
        with self._lock:
            self._values["link_conflict"] = str(conflict)

    def on_gimbal_attitude(self, pitch_deg: float, yaw_deg: float, now_s: float) -> None:
        """GIMBAL_DEVICE_ATTITUDE_STATUS as pitch from the horizon and yaw from the
        heading (deg); stamped only when both are finite."""
        if math.isfinite(pitch_deg) and math.isfinite(yaw_deg):
            self._set(
                now_s, gimbal_pitch_deg=float(pitch_deg), gimbal_yaw_deg=float(yaw_deg),
                t_gimbal_s=now_s,
            )  # fmt: skip

    def on_gimbal_controller(self, controller: str) -> None:
        """Who the gimbal manager says controls the gimbal ("", "app", "system S ...")."""
        with self._lock:
            self._values["gimbal_controller"] = str(controller)

    def on_connected(self, connected: bool, now_s: float) -> None:
        """The system's connection state; not telemetry, so ``last_update_s`` stays."""
        del now_s
        with self._lock:
            self._values["connected"] = bool(connected)

    def snapshot(self) -> Telemetry:
        """The current values as a frozen ``Telemetry`` with ``t_s`` = last update."""
        with self._lock:
            values, t_s = dict(self._values), self._t_s
            invalid = ",".join(sorted(self._invalid))
        return dataclasses.replace(Telemetry(), t_s=t_s, invalid=invalid, **values)
