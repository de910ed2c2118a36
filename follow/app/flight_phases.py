"""Take-off at the start of a run, and the shutdown at its end, with every wait bounded.

Take-off happens only where the config allows arming and take-off (the sim and SITL
configs). The shutdown disengages, then lands or holds as configured; each of its waits
ends at ``flight.shutdown_timeout_s``, at once when the vehicle has sent nothing for
``safety.telemetry_timeout_s`` (it is gone: nothing to command), and at once on a second
SIGINT or SIGTERM (``force``). It never raises: what goes wrong is a published fault.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Awaitable, Callable
from typing import Any

from follow.config import AppConfig, FlightConfig
from follow.core.types import FlightMode
from follow.flight_link import FlightLinkError, MavsdkFlightLink

__all__ = ["Shutdown", "take_off"]

_log = logging.getLogger(__name__)

_TAKEOFF_TIMEOUT_S = 60.0
_SETTLE_S = 5.0


async def take_off(
    link: MavsdkFlightLink, flight: FlightConfig, clock: Callable[[], float]
) -> None:
    """Arm and take off to ``flight.takeoff_alt_m`` where the config allows it and the
    vehicle is on the ground; then let the autopilot settle (PX4 into Hold; ArduCopter
    stays in GUIDED)."""
    if link.telemetry().in_air:
        return
    if not (flight.allow_arm and flight.allow_takeoff):
        _log.info("vehicle on the ground; arming and take-off not allowed by the config")
        return
    _log.info("arming and taking off to %.1f m", flight.takeoff_alt_m)
    await link.arm()
    await link.takeoff(flight.takeoff_alt_m)
    deadline = clock() + _TAKEOFF_TIMEOUT_S
    while clock() < deadline:
        tel = link.telemetry()
        if tel.in_air and tel.height_m >= flight.takeoff_alt_m - 0.5:
            break
        await asyncio.sleep(0.1)
    else:
        raise FlightLinkError(
            f"take-off did not reach {flight.takeoff_alt_m} m in {_TAKEOFF_TIMEOUT_S:g} s"
        )
    settled = FlightMode.OFFBOARD if link.autopilot == "ardupilot" else FlightMode.HOLD
    deadline = clock() + _SETTLE_S
    while link.telemetry().flight_mode != settled and clock() < deadline:
        await asyncio.sleep(0.05)


class Shutdown:
    """The end of a run against ``link``; ``fault(where, detail)`` reports."""

    def __init__(
        self,
        link: MavsdkFlightLink,
        config: AppConfig,
        clock: Callable[[], float],
        force: threading.Event,
        fault: Callable[[str, str], None],
    ) -> None:
        self.link = link
        self.config = config
        self.clock = clock
        self.force = force
        self.fault = fault

    async def run(
        self, disengage: Awaitable[Any] | None, on_transitions: Callable[[], None]
    ) -> None:
        """Disengage (the operator facade's, recorded), then land or hold; never raises."""
        deadline_s = self.clock() + self.config.flight.shutdown_timeout_s
        link = self.link
        try:
            if disengage is not None:
                await self._bounded(disengage, deadline_s)
            on_transitions()
            tel = link.telemetry()
            if self.vehicle_gone():
                _log.info("shutdown: the vehicle is gone (silent %.1f s): nothing to command",
                          link.silent_s())  # fmt: skip
                return
            if not tel.connected or not tel.in_air:
                return
            if not link.may_command_mode:  # the pilot's, a ground station's or a failsafe's
                _log.info("vehicle in %s, a mode the app did not set: no mode commanded at "
                          "shutdown", tel.flight_mode.value)  # fmt: skip
                return
            flight = self.config.flight
            if flight.land_on_exit and flight.allow_takeoff:
                _log.info("landing")
                await self._bounded(link.land(), deadline_s)
                await self._wait_for(lambda: not link.telemetry().in_air, deadline_s)
            elif tel.flight_mode == FlightMode.OFFBOARD:
                await self._bounded(link.hold(), deadline_s)
        except (FlightLinkError, TimeoutError) as exc:
            self.fault("shutdown", str(exc))

    def vehicle_gone(self) -> bool:
        """The vehicle sent nothing for ``safety.telemetry_timeout_s`` (or the link is down)."""
        timeout_s = self.config.safety.telemetry_timeout_s
        return self.link.silent_s() > timeout_s or not self.link.telemetry().connected

    def over(self) -> str | None:
        """Why the shutdown's waits should end now, or None."""
        if self.force.is_set():
            return "a second signal"
        if self.vehicle_gone():
            return "the vehicle is gone"
        return None

    async def _bounded(self, step: Awaitable[Any], deadline_s: float) -> Any:
        """Await one step until ``deadline_s``, the vehicle's loss or a second signal,
        whichever comes first (TimeoutError then)."""
        task = asyncio.ensure_future(step)
        try:
            while not task.done():
                over = self.over()
                remaining = deadline_s - self.clock()
                if over is not None or remaining <= 0:
                    task.cancel()
                    raise TimeoutError(f"shutdown step abandoned: {over or 'timeout'}")
                await asyncio.wait({task}, timeout=min(0.1, remaining))
            return task.result()
        finally:
            if not task.done():
                task.cancel()

    async def _wait_for(self, predicate: Callable[[], bool], deadline_s: float) -> None:
        """Wait until ``predicate`` holds; TimeoutError at ``deadline_s``, when the vehicle
        is gone or on a second signal, saying which."""
        start = self.clock()
        while not predicate():
            over = self.over()
            if over is not None:
                raise TimeoutError(f"stopped waiting after {self.clock() - start:.1f} s: {over}")
            if self.clock() > deadline_s:
                raise TimeoutError(f"condition not met in {deadline_s - start:.1f} s")
            await asyncio.sleep(0.05)
