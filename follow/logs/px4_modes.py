"""Names of PX4's ``vehicle_status.nav_state`` values.

The numbering is PX4's ``vehicle_status`` message. Slots PX4 has since freed carry the
name they had in the firmware that used them, since only older logs contain them.
"""

from __future__ import annotations

__all__ = ["nav_state_name"]

_NAV_STATE_NAMES = {
    0: "MANUAL",
    1: "ALTCTL",
    2: "POSCTL",
    3: "AUTO_MISSION",
    4: "AUTO_LOITER",
    5: "AUTO_RTL",
    6: "POSITION_SLOW",
    7: "AUTO_RTGS",
    8: "AUTO_LANDENGFAIL",
    9: "AUTO_LANDGPSFAIL",
    10: "ACRO",
    11: "UNUSED",
    12: "DESCEND",
    13: "TERMINATION",
    14: "OFFBOARD",
    15: "STAB",
    16: "RATTITUDE",
    17: "AUTO_TAKEOFF",
    18: "AUTO_LAND",
    19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND",
    21: "ORBIT",
    22: "AUTO_VTOL_TAKEOFF",
    **{23 + i: f"EXTERNAL{i + 1}" for i in range(8)},
}


def nav_state_name(nav_state: int) -> str:
    """The PX4 name of a nav_state value, or ``NAV_STATE_<n>`` when unknown."""
    return _NAV_STATE_NAMES.get(int(nav_state), f"NAV_STATE_{int(nav_state)}")
