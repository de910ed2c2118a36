"""Who owns the flight mode: the app commands a mode only while the vehicle is in one it set.

The rule (docs/safety.md): the app may command a flight mode (Hold, Land, RTL, stopping
offboard, which PX4 turns into Hold) only while the vehicle is in a mode that the app set
itself, or in the mode that follows from it on its own (take-off ends in Hold, RTL ends
in Land). Once the vehicle is in any other mode (a pilot's stick mode, a ground
station's RTL or mission, the autopilot's own failsafe), the app has yielded: it stops
its setpoints without stopping offboard and never commands a mode again, until an
explicit grant (the operator engages anew, or a config-allowed take-off).

A mode report can be older than the app's newest command: heartbeats come at about
1 Hz, and a report queued while the event loop was held up arrives late. So until the
vehicle is seen in the newest command's mode, the modes it could still report from
before the command (the mode read when it went out, and the modes of the app's
previous commands, not yet seen) are not someone else's; and a reading taken while an
earlier command was still unseen confirms nothing. Every other mode yields at once.

Pure and thread-safe (the dead-man's watchdog asks from its own thread).
"""

from __future__ import annotations

import threading
from enum import Enum

from follow.core.types import FlightMode

__all__ = ["ModeAuthority", "ModeCommand"]


class ModeCommand(str, Enum):
    """The mode commands the app sends."""

    TAKEOFF = "takeoff"
    OFFBOARD = "offboard"
    HOLD = "hold"  # also stopping offboard: PX4 then holds
    LAND = "land"
    RTL = "rtl"


# The modes each command leaves the vehicle in, its own follow-ups included.
_RESULTS: dict[ModeCommand, frozenset[FlightMode]] = {
    ModeCommand.TAKEOFF: frozenset({FlightMode.TAKEOFF, FlightMode.HOLD}),
    ModeCommand.OFFBOARD: frozenset({FlightMode.OFFBOARD}),
    ModeCommand.HOLD: frozenset({FlightMode.HOLD}),
    ModeCommand.LAND: frozenset({FlightMode.LAND, FlightMode.HOLD, FlightMode.READY}),
    ModeCommand.RTL: frozenset(
        {FlightMode.RETURN_TO_LAUNCH, FlightMode.LAND, FlightMode.HOLD, FlightMode.READY}
    ),
}


# ArduCopter: take-off is GUIDED and stays GUIDED; LAND stays LAND on the ground; Hold is
# BRAKE. LOITER (a pilot's hold) is not among them.
_ARDUPILOT_RESULTS: dict[ModeCommand, frozenset[FlightMode]] = _RESULTS | {
    ModeCommand.TAKEOFF: frozenset({FlightMode.OFFBOARD}),
    ModeCommand.LAND: frozenset({FlightMode.LAND}),
    ModeCommand.RTL: frozenset({FlightMode.RETURN_TO_LAUNCH, FlightMode.LAND}),
}


class ModeAuthority:
    """Tracks the modes the app set and whether it has yielded (see the module docstring).

    ``grant`` starts an app-owned episode (engage, a config-allowed take-off);
    ``commanded`` records a follow-up command within it; ``observe`` is fed every
    reported mode (each report once). Until the commanded mode is first seen, the mode
    the vehicle was in when the command went out, and the modes of an earlier command
    not yet seen, are tolerated (the switch takes a heartbeat or two).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._owned: frozenset[FlightMode] = frozenset()
        self._transit: frozenset[FlightMode] = frozenset()
        self._yielded_to: FlightMode | None = None
        self._confirmed = False  # an owned mode has been seen since the last command
        self._command: ModeCommand | None = None  # the newest command (grant or follow-up)
        self._results = _RESULTS

    def use_ardupilot(self) -> None:
        """Judge modes as ArduCopter sets them (the flight link found an ArduPilot)."""
        with self._lock:
            self._results = _ARDUPILOT_RESULTS

    @property
    def may_command(self) -> bool:
        """Whether the app may command a flight mode now."""
        with self._lock:
            return bool(self._owned)

    @property
    def yielded_to(self) -> FlightMode | None:
        """The mode someone else set, once the app has yielded (None otherwise)."""
        with self._lock:
            return self._yielded_to

    @property
    def pending(self) -> ModeCommand | None:
        """The app's newest mode command while the vehicle has not yet been seen in a
        mode it sets (None once seen, or once the app has yielded): until then, the
        mode read may be from before the command."""
        with self._lock:
            return self._command if self._owned and not self._confirmed else None

    def grant(self, command: ModeCommand, current: FlightMode) -> None:
        """An explicit grant: the app now owns the mode ``command`` sets."""
        with self._lock:
            self._yielded_to = None
            self._set(command, current)

    def commanded(self, command: ModeCommand, current: FlightMode) -> bool:
        """Record a follow-up command; False (and nothing recorded) once yielded."""
        with self._lock:
            if not self._owned:
                return False
            self._set(command, current)
            return True

    def observe(self, mode: FlightMode) -> bool:
        """Feed one reported mode; True when this observation made the app yield.

        UNKNOWN (no heartbeat decoded yet, or a mode with no name here) yields only once
        the commanded mode has been seen: after that it is someone else's mode.
        """
        with self._lock:
            if not self._owned:
                return False
            if mode in self._owned:
                self._transit = frozenset()
                self._confirmed = True
                return False
            if mode in self._transit or (mode == FlightMode.UNKNOWN and not self._confirmed):
                return False
            self._owned = self._transit = frozenset()
            self._yielded_to = mode
            return True

    def _set(self, command: ModeCommand, current: FlightMode) -> None:
        owned = self._results[command]
        # While the previous command is unseen, the reading may predate it: it neither
        # confirms this command nor rules out the previous command's modes still showing.
        earlier_unseen = bool(self._owned) and not self._confirmed
        tolerated = {current} | (self._owned | self._transit if earlier_unseen else set())
        self._command = command
        self._owned = owned
        self._confirmed = current in owned and not earlier_unseen
        self._transit = frozenset() if self._confirmed else frozenset(tolerated) - owned
