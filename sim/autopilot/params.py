"""The PX4 parameters the sim autopilot serves over the MAVLink parameter protocol."""

from __future__ import annotations

import math
import struct
import threading
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "DEFAULT_PARAMS",
    "GIMBAL_PARAMS",
    "MAV_PARAM_TYPE_INT32",
    "MAV_PARAM_TYPE_REAL32",
    "ParamError",
    "ParamSpec",
    "ParamStore",
    "decode_param_value",
    "encode_param_value",
]

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


class ParamError(ValueError):
    """An unknown parameter name or a value of the wrong kind."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name (at most 16 characters), default, whether it is an integer."""

    name: str
    default: float
    is_int: bool = False

    @property
    def mav_type(self) -> int:
        """MAV_PARAM_TYPE of the parameter."""
        return MAV_PARAM_TYPE_INT32 if self.is_int else MAV_PARAM_TYPE_REAL32


DEFAULT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("BAT_CRIT_THR", 0.07),
    ParamSpec("BAT_EMERGEN_THR", 0.05),
    ParamSpec("BAT_LOW_THR", 0.15),
    ParamSpec("COM_DISARM_LAND", 2.0),
    ParamSpec("COM_LOW_BAT_ACT", 3, is_int=True),
    ParamSpec("COM_DISARM_PRFLT", 10.0),
    ParamSpec("COM_OBL_RC_ACT", 0, is_int=True),
    ParamSpec("COM_OF_LOSS_T", 1.0),
    ParamSpec("COM_RC_IN_MODE", 1, is_int=True),
    ParamSpec("MAV_SYS_ID", 1, is_int=True),
    ParamSpec("MAV_TYPE", 2, is_int=True),
    ParamSpec("MIS_TAKEOFF_ALT", 2.5),
    ParamSpec("MPC_LAND_SPEED", 0.7),
    ParamSpec("MPC_TKO_RAMP_T", 3.0),
    ParamSpec("MPC_TKO_SPEED", 1.5),
    ParamSpec("MPC_XY_CRUISE", 5.0),
    ParamSpec("MPC_XY_VEL_MAX", 12.0),
    ParamSpec("MPC_YAWRAUTO_MAX", 45.0),
    ParamSpec("MPC_Z_VEL_MAX_DN", 1.5),
    ParamSpec("MPC_Z_VEL_MAX_UP", 3.0),
    ParamSpec("NAV_DLL_ACT", 0, is_int=True),
    ParamSpec("NAV_RCL_ACT", 2, is_int=True),
    ParamSpec("RTL_DESCEND_ALT", 30.0),
    ParamSpec("RTL_RETURN_ALT", 60.0),
    # The sim's own, as in PX4 SITL: SIM_BAT_DRAIN > 0 drains a full battery in that many
    # seconds (PX4's simulator does the same), down to SIM_BAT_MIN_PCT; SIM_ATT_NAN = 1
    # sends NaN in ATTITUDE (a failing estimator), for fault tests.
    ParamSpec("SIM_ATT_NAN", 0, is_int=True),
    ParamSpec("SIM_BAT_DRAIN", 0.0),
    ParamSpec("SIM_BAT_MIN_PCT", 0.0),
    ParamSpec("SYS_AUTOSTART", 10040, is_int=True),
)

# The sim's own, served only by a vehicle with a gimbal (either personality):
# SIM_GIMBAL_FAIL = 1 fails the gimbal device: it stops moving and stops sending
# GIMBAL_DEVICE_ATTITUDE_STATUS (and answers nothing), for fault tests.
GIMBAL_PARAMS: tuple[ParamSpec, ...] = (ParamSpec("SIM_GIMBAL_FAIL", 0, is_int=True),)


def encode_param_value(value: float, is_int: bool) -> float:
    """PARAM_VALUE ``param_value`` as PX4 writes it: integers byte-wise in the float."""
    if is_int:
        return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])
    return float(value)


def decode_param_value(raw: float, mav_type: int) -> float:
    """Inverse of :func:`encode_param_value` for a received PARAM_SET."""
    if mav_type == MAV_PARAM_TYPE_REAL32:
        return float(raw)
    # Byte-wise encoding of an integer type (PX4 announces PARAM_ENCODE_BYTEWISE).
    return float(struct.unpack("<i", struct.pack("<f", raw))[0])


class ParamStore:
    """Thread-safe parameter table with PX4's names, types and defaults."""

    def __init__(
        self,
        overrides: Mapping[str, float] | None = None,
        specs: tuple[ParamSpec, ...] = DEFAULT_PARAMS,
    ) -> None:
        self._specs = {s.name: s for s in sorted(specs, key=lambda s: s.name)}
        self._names = list(self._specs)
        self._values = {s.name: float(s.default) for s in self._specs.values()}
        self._lock = threading.Lock()
        for name, value in (overrides or {}).items():
            self.set(name, value)

    @property
    def names(self) -> list[str]:
        """Parameter names in index order."""
        return list(self._names)

    def spec(self, name: str) -> ParamSpec:
        """The spec of a parameter; ParamError when unknown."""
        try:
            return self._specs[name]
        except KeyError as exc:
            raise ParamError(f"unknown parameter {name!r}") from exc

    def index(self, name: str) -> int:
        """Index of a parameter in the table."""
        self.spec(name)
        return self._names.index(name)

    def name_at(self, index: int) -> str:
        """Name at an index; ParamError when out of range."""
        if not 0 <= index < len(self._names):
            raise ParamError(f"parameter index {index} out of range")
        return self._names[index]

    def get(self, name: str) -> float:
        """Current value (integers as whole floats)."""
        self.spec(name)
        with self._lock:
            return self._values[name]

    def get_int(self, name: str) -> int:
        """Current value as an integer."""
        return int(self.get(name))

    def set(self, name: str, value: float) -> float:
        """Set a value, rounding integers; ParamError on unknown names or non-finite values."""
        spec = self.spec(name)
        if not math.isfinite(value):
            raise ParamError(f"parameter {name} must be finite, got {value}")
        stored = float(round(value)) if spec.is_int else float(value)
        with self._lock:
            self._values[name] = stored
        return stored

    def __len__(self) -> int:
        return len(self._names)
