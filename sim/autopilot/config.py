"""Configuration of the sim autopilot (frozen values, checked on construction)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from sim.autopilot.gimbal import GimbalConfig

__all__ = [
    "ARDUCOPTER_STREAM_RATES_HZ",
    "DEFAULT_STREAM_RATES_HZ",
    "AutopilotConfig",
    "AutopilotConfigError",
]

# PX4's onboard-link rates (the link MAVSDK uses on 14540).
DEFAULT_STREAM_RATES_HZ: Mapping[str, float] = MappingProxyType(
    {
        "HEARTBEAT": 1.0,
        "SYS_STATUS": 5.0,
        "HOME_POSITION": 0.5,
        "EXTENDED_SYS_STATE": 5.0,
        "LOCAL_POSITION_NED": 30.0,
        "ATTITUDE": 100.0,
        "GLOBAL_POSITION_INT": 50.0,
        "GPS_RAW_INT": 5.0,
        "BATTERY_STATUS": 1.0,
        "ALTITUDE": 10.0,
        "EKF_STATUS_REPORT": 0.0,  # ArduPilot's; PX4 sends none
    }
)

# Copter's SRx_ defaults are 0: only HEARTBEAT goes out until a ground station asks.
ARDUCOPTER_STREAM_RATES_HZ: Mapping[str, float] = MappingProxyType(
    {
        "HEARTBEAT": 1.0,
        "SYS_STATUS": 0.0,
        "HOME_POSITION": 0.0,
        "EXTENDED_SYS_STATE": 0.0,
        "LOCAL_POSITION_NED": 0.0,
        "ATTITUDE": 0.0,
        "GLOBAL_POSITION_INT": 0.0,
        "GPS_RAW_INT": 0.0,
        "BATTERY_STATUS": 0.0,
        "ALTITUDE": 0.0,
        "EKF_STATUS_REPORT": 0.0,
    }
)

AUTOPILOTS = ("px4", "ardupilot")


class AutopilotConfigError(ValueError):
    """An autopilot configuration value is out of range."""


@dataclass(frozen=True)
class AutopilotConfig:
    """How the sim autopilot behaves beyond its PX4 parameters.

    ``mode_report_delay_s`` delays the mode shown in HEARTBEAT (a real PX4 showed a
    mode change about a second after the command was acknowledged: this delay plus the
    1 Hz heartbeat phase). ``rc_present`` False makes Position/Altitude/Stabilized
    unavailable, as on a vehicle without an RC link. ``speed_factor`` runs simulated
    time faster (>1) or slower than the wall clock; stream rates stay in wall time.
    ``autopilot`` picks the personality: ``px4`` or ``ardupilot`` (ArduCopter), which
    has its own modes, parameters and default stream rates (``sim.autopilot.ardupilot``).
    ``gimbal`` adds a stabilised camera gimbal with the autopilot as its gimbal manager
    (``sim.autopilot.gimbal``; off by default).
    """

    autopilot: str = "px4"

    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_amsl_m: float = 488.0
    physics_rate_hz: float = 100.0
    speed_factor: float = 1.0
    mode_report_delay_s: float = 0.5
    boot_health_delay_s: float = 2.0
    land_detect_s: float = 1.0
    failsafe_check_hz: float = 10.0
    rc_present: bool = False
    battery_capacity_mah: float = 5000.0
    battery_cells: int = 4
    hover_current_a: float = 15.0
    stream_rates_hz: Mapping[str, float] = field(default_factory=dict)  # overrides
    gimbal: GimbalConfig = field(default_factory=GimbalConfig)

    def __post_init__(self) -> None:
        if self.autopilot not in AUTOPILOTS:
            raise AutopilotConfigError(
                f"autopilot must be one of {', '.join(AUTOPILOTS)}, got {self.autopilot!r}"
            )
        if not -90.0 <= self.home_lat_deg <= 90.0:
            raise AutopilotConfigError(
                f"home_lat_deg must be in [-90, 90], got {self.home_lat_deg}"
            )
        if not -180.0 <= self.home_lon_deg <= 180.0:
            raise AutopilotConfigError(
                f"home_lon_deg must be in [-180, 180], got {self.home_lon_deg}"
            )
        for name in (
            "physics_rate_hz",
            "speed_factor",
            "failsafe_check_hz",
            "battery_capacity_mah",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise AutopilotConfigError(f"{name} must be > 0, got {value}")
        for name in (
            "mode_report_delay_s",
            "boot_health_delay_s",
            "land_detect_s",
            "hover_current_a",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise AutopilotConfigError(f"{name} must be >= 0, got {value}")
        if not 1 <= self.battery_cells <= 14:
            raise AutopilotConfigError(
                f"battery_cells must be in [1, 14], got {self.battery_cells}"
            )
        unknown = set(self.stream_rates_hz) - set(DEFAULT_STREAM_RATES_HZ)
        if unknown:
            raise AutopilotConfigError(f"unknown streams in stream_rates_hz: {sorted(unknown)}")
        for name, rate in self.stream_rates_hz.items():
            if not (math.isfinite(rate) and rate >= 0.0):
                raise AutopilotConfigError(f"stream rate of {name} must be >= 0 Hz, got {rate}")

    def default_rate_hz(self, name: str) -> float:
        """The personality's default rate of a stream (what SET_MESSAGE_INTERVAL 0 restores)."""
        if self.autopilot == "ardupilot":
            return ARDUCOPTER_STREAM_RATES_HZ[name]
        return DEFAULT_STREAM_RATES_HZ[name]

    def stream_rate_hz(self, name: str) -> float:
        """Configured rate of a stream (the personality's default when not overridden)."""
        return float(self.stream_rates_hz.get(name, self.default_rate_hz(name)))
