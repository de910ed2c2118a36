"""The flight link section: how to reach the autopilot and what we may do."""

from __future__ import annotations

from pydantic import Field

from follow.config._base import Section

__all__ = ["FlightConfig"]


class FlightConfig(Section):
    """MAVSDK connection, setpoint rate and permissions."""

    url: str = Field(
        default="udpin://127.0.0.1:14540",
        min_length=1,
        description="MAVSDK connection URL, e.g. 'udpin://0.0.0.0:14540', 'serial:///dev/ttyACM0:57600'.",
    )
    connect_timeout_s: float = Field(
        default=10.0, gt=0.0, le=300.0, description="Give up one connection attempt after this (s)."
    )
    connect_retries: int = Field(
        default=3, ge=0, le=100, description="Further attempts after the first."
    )
    retry_backoff_s: float = Field(
        default=1.0, gt=0.0, le=60.0, description="Initial wait between attempts, doubling (s)."
    )
    health_timeout_s: float = Field(
        default=30.0,
        gt=0.0,
        le=600.0,
        description="Wait this long for position and home health (s).",
    )
    setpoint_hz: float = Field(
        default=30.0, ge=20.0, le=100.0, description="Rate of the offboard setpoint loop (Hz)."
    )
    worker_nice: int = Field(
        default=0,
        ge=0,
        le=19,
        description="Niceness added to the tracking and frame threads, so that the control "
        "loop (the event loop's thread) gets the CPU first on a busy machine; 0: off (the "
        "default: measured, it cost the tracker a third of its rate and the loop kept its "
        "rate without it, docs/tracker.md).",
    )
    telemetry_hz: float = Field(
        default=20.0, ge=1.0, le=100.0, description="Requested telemetry stream rate (Hz)."
    )
    allow_arm: bool = Field(default=False, description="The app may arm the vehicle.")
    allow_takeoff: bool = Field(default=False, description="The app may command a takeoff.")
    takeoff_alt_m: float = Field(
        default=10.0, ge=1.0, le=120.0, description="Takeoff altitude above home (m)."
    )
    land_on_exit: bool = Field(
        default=False, description="Land at shutdown (otherwise hold); only if allow_takeoff."
    )
    shutdown_timeout_s: float = Field(
        default=60.0,
        ge=5.0,
        le=600.0,
        description="The longest a shutdown waits for the vehicle (landing, the final mode); "
        "it ends at once when the vehicle is gone, and on a second SIGINT (s).",
    )
