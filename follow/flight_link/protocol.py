"""``FlightLink``: what the app needs of an autopilot link, whatever library is behind it."""

from __future__ import annotations

from types import TracebackType
from typing import Protocol, runtime_checkable

from follow.core.types import Telemetry, VelocityCommand

__all__ = ["FlightLink"]


@runtime_checkable
class FlightLink(Protocol):
    """An async context manager: entering connects (``connect``), leaving releases all.

    Actions raise ``FlightLinkError`` subclasses. ``send`` forwards exactly the command
    it is given: the app's own setpoint loop (20 Hz or more) decides what to send.
    """

    async def __aenter__(self) -> FlightLink: ...

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...

    async def connect(self) -> None:
        """Connect with timeout and retries, then wait for the health gate."""
        ...

    async def arm(self) -> None:
        """Arm the motors (only where the config allows it)."""
        ...

    async def takeoff(self, altitude_m: float | None = None) -> None:
        """Take off to ``altitude_m`` above home (only where the config allows it)."""
        ...

    async def land(self) -> None:
        """Land where the vehicle is."""
        ...

    async def hold(self) -> None:
        """Hold position (PX4 Hold/Loiter)."""
        ...

    async def return_to_launch(self) -> None:
        """Return to launch."""
        ...

    async def start_offboard(self, initial: VelocityCommand) -> None:
        """Set ``initial`` as the setpoint, then switch to offboard."""
        ...

    async def send(self, command: VelocityCommand) -> None:
        """Send one body-frame velocity setpoint."""
        ...

    async def stop_offboard(self) -> None:
        """Leave offboard; the autopilot holds."""
        ...

    async def stop_setpoints(self) -> None:
        """Stop our setpoints without commanding any mode (the pilot has the vehicle)."""
        ...

    def emergency_stop(self) -> str:
        """Zero setpoint then Hold, blocking, from any thread (works with the loop stuck)."""
        ...

    def telemetry(self) -> Telemetry:
        """The latest telemetry snapshot (``t_s`` = monotonic time of its last update)."""
        ...

    @property
    def offboard_active(self) -> bool:
        """Whether we started offboard and have not stopped it."""
        ...
