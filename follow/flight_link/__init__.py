"""The link to the autopilot: the ``FlightLink`` protocol and its MAVSDK implementation."""

from follow.flight_link.errors import (
    FlightLinkClosedError,
    FlightLinkCommandError,
    FlightLinkConflictError,
    FlightLinkConnectError,
    FlightLinkError,
    FlightLinkHealthError,
    FlightLinkNotAllowedError,
    FlightLinkOffboardError,
    FlightLinkPortInUseError,
)
from follow.flight_link.mavsdk_link import MavsdkFlightLink
from follow.flight_link.protocol import FlightLink
from follow.flight_link.telemetry_fold import TelemetryFold, flight_mode_from_mavsdk

__all__ = [
    "FlightLink",
    "FlightLinkClosedError",
    "FlightLinkCommandError",
    "FlightLinkConflictError",
    "FlightLinkConnectError",
    "FlightLinkError",
    "FlightLinkHealthError",
    "FlightLinkNotAllowedError",
    "FlightLinkOffboardError",
    "FlightLinkPortInUseError",
    "MavsdkFlightLink",
    "TelemetryFold",
    "flight_mode_from_mavsdk",
]
