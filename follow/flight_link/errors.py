"""The flight link's exception tree; MAVSDK errors are converted to these with ``from``."""

from __future__ import annotations

__all__ = [
    "FlightLinkClosedError",
    "FlightLinkCommandError",
    "FlightLinkConflictError",
    "FlightLinkConnectError",
    "FlightLinkError",
    "FlightLinkHealthError",
    "FlightLinkNotAllowedError",
    "FlightLinkOffboardError",
    "FlightLinkPortInUseError",
]


class FlightLinkError(Exception):
    """Anything that went wrong on the link to the autopilot."""


class FlightLinkConnectError(FlightLinkError):
    """No autopilot answered within the timeout and retries, or the URL was refused."""


class FlightLinkHealthError(FlightLinkConnectError):
    """An autopilot answered but did not report healthy (position, home) in time."""


class FlightLinkPortInUseError(FlightLinkConnectError):
    """The UDP port the link would listen on is bound by another process."""


class FlightLinkConflictError(FlightLinkConnectError):
    """Two autopilots answer on the link (see ``follow.flight_link.sources``)."""


class FlightLinkClosedError(FlightLinkError):
    """The link is not connected (not entered yet, or already closed)."""


class FlightLinkNotAllowedError(FlightLinkError):
    """The config does not allow this action (arm or takeoff)."""


class FlightLinkCommandError(FlightLinkError):
    """The autopilot refused or did not acknowledge an action.

    ``action`` is our name of it (``arm``, ``hold``, ...); ``result`` the MAVSDK result
    name (``COMMAND_DENIED``, ``TIMEOUT``, ...) where there was one.
    """

    def __init__(self, action: str, result: str, detail: str = "") -> None:
        message = f"{action} failed: {result}" + (f" ({detail})" if detail else "")
        super().__init__(message)
        self.action = action
        self.result = result


class FlightLinkOffboardError(FlightLinkCommandError):
    """Offboard could not start, stop or take a setpoint."""
