"""PX4 flight modes as they appear on MAVLink, and landed states."""

from __future__ import annotations

from enum import Enum, IntEnum

from follow.core import FlightMode

__all__ = [
    "BASE_MODE_ARMED",
    "BASE_MODE_CUSTOM_ENABLED",
    "LandedState",
    "Px4Mode",
    "base_mode",
]

BASE_MODE_CUSTOM_ENABLED = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
BASE_MODE_ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED


class LandedState(IntEnum):
    """MAV_LANDED_STATE as sent in EXTENDED_SYS_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class Px4Mode(Enum):
    """PX4 modes as ``(main, sub)``; ``custom_mode = (main << 16) | (sub << 24)``."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    READY = (4, 1)
    TAKEOFF = (4, 2)
    HOLD = (4, 3)
    MISSION = (4, 4)
    RTL = (4, 5)
    LAND = (4, 6)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def main(self) -> int:
        """PX4 main mode number."""
        return self.value[0]

    @property
    def sub(self) -> int:
        """PX4 auto sub-mode number (0 outside AUTO)."""
        return self.value[1]

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT ``custom_mode`` field."""
        return (self.main << 16) | (self.sub << 24)

    @property
    def needs_manual_control(self) -> bool:
        """Modes that need an RC or manual-control input to run."""
        return self in (
            Px4Mode.MANUAL,
            Px4Mode.ALTCTL,
            Px4Mode.POSCTL,
            Px4Mode.ACRO,
            Px4Mode.STABILIZED,
        )

    @property
    def flight_mode(self) -> FlightMode:
        """The app's name for this mode (as MAVSDK reports it)."""
        return _FLIGHT_MODES[self]

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> Px4Mode | None:
        """The mode for a DO_SET_MODE ``(main, sub)`` pair, or None when unknown.

        An AUTO main mode with sub 0 means Hold (loiter), as PX4 reads it.
        """
        if main == 4 and sub == 0:
            return cls.HOLD
        for mode in cls:
            if mode.main == main and ((mode.main == 4 and mode.sub == sub) or mode.main != 4):
                return mode
        return None


_FLIGHT_MODES = {
    Px4Mode.MANUAL: FlightMode.MANUAL,
    Px4Mode.ALTCTL: FlightMode.ALTCTL,
    Px4Mode.POSCTL: FlightMode.POSCTL,
    Px4Mode.READY: FlightMode.READY,
    Px4Mode.TAKEOFF: FlightMode.TAKEOFF,
    Px4Mode.HOLD: FlightMode.HOLD,
    Px4Mode.MISSION: FlightMode.MISSION,
    Px4Mode.RTL: FlightMode.RETURN_TO_LAUNCH,
    Px4Mode.LAND: FlightMode.LAND,
    Px4Mode.ACRO: FlightMode.ACRO,
    Px4Mode.OFFBOARD: FlightMode.OFFBOARD,
    Px4Mode.STABILIZED: FlightMode.STABILIZED,
}


def base_mode(armed: bool) -> int:
    """HEARTBEAT ``base_mode``: custom mode always, plus the armed bit."""
    return BASE_MODE_CUSTOM_ENABLED | (BASE_MODE_ARMED if armed else 0)
