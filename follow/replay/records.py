"""Recorded JSON values back into the pipeline's value objects.

The recorder writes non-finite floats as ``null`` (strict JSON); here ``null`` in a float
field becomes NaN again, so a replayed stage sees exactly the value the live stage saw
(JSON floats round-trip exactly).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, TypeVar

from follow.core.types import (
    FlightMode,
    FollowState,
    GimbalCommand,
    TargetEstimate,
    Telemetry,
    TrackUpdate,
    VelocityCommand,
)

__all__ = [
    "RecordError",
    "command_from",
    "command_to_dict",
    "estimate_from",
    "gimbal_command_from",
    "state_from",
    "telemetry_from",
    "track_from",
]

T = TypeVar("T")


class RecordError(ValueError):
    """A recorded line lacks a field the replay needs, or holds a wrong type."""


def _float(value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RecordError(f"expected a number, got {value!r}")
    return float(value)


def _build(cls: type[T], data: Mapping[str, Any], required: tuple[str, ...] = ()) -> T:
    """A dataclass from a mapping: floats from numbers or null, unknown keys ignored."""
    if not isinstance(data, Mapping):
        raise RecordError(f"{cls.__name__}: expected an object, got {type(data).__name__}")
    missing = [name for name in required if name not in data]
    if missing:
        raise RecordError(f"{cls.__name__}: missing {', '.join(missing)}")
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name not in data:
            continue
        value = data[f.name]
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        if kind == "float":
            kwargs[f.name] = _float(value)
        elif kind == "bool":
            kwargs[f.name] = bool(value)
        elif kind == "int":
            kwargs[f.name] = int(value)
        elif kind == "FlightMode":
            kwargs[f.name] = _mode(value)
        elif "tuple" in kind:
            kwargs[f.name] = tuple(_float(v) for v in value)
        else:
            kwargs[f.name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise RecordError(f"{cls.__name__}: {exc}") from exc


def _mode(value: Any) -> FlightMode:
    try:
        return FlightMode(value)
    except ValueError:
        return FlightMode.UNKNOWN


def telemetry_from(data: Mapping[str, Any]) -> Telemetry:
    """A ``Telemetry`` snapshot from its recorded dict."""
    return _build(Telemetry, data)


def command_from(data: Mapping[str, Any] | None) -> VelocityCommand:
    """A ``VelocityCommand`` from its recorded dict (None: zero)."""
    if data is None:
        return VelocityCommand.zero()
    return _build(VelocityCommand, data)


def gimbal_command_from(data: Mapping[str, Any] | None) -> GimbalCommand | None:
    """A ``GimbalCommand`` from its recorded dict (None: the gimbal was not pointed)."""
    if data is None:
        return None
    return _build(GimbalCommand, data, required=("pitch_rate_deg_s", "yaw_rate_deg_s"))


def command_to_dict(command: VelocityCommand) -> dict[str, float]:
    """The four axes of a command by name."""
    return dataclasses.asdict(command)


def track_from(data: Mapping[str, Any] | None) -> TrackUpdate | None:
    """A ``TrackUpdate`` from its recorded dict (None stays None)."""
    if data is None:
        return None
    return _build(TrackUpdate, data, required=("box_xywh", "score", "lost", "t_capture_s"))


def estimate_from(data: Mapping[str, Any] | None) -> TargetEstimate | None:
    """A ``TargetEstimate`` from its recorded dict (None stays None)."""
    if data is None:
        return None
    return _build(TargetEstimate, data, required=("t_s", "box_xywh_px", "range_m"))


def state_from(value: Any) -> FollowState:
    """A ``FollowState`` from its recorded name."""
    try:
        return FollowState(value)
    except ValueError as exc:
        raise RecordError(f"unknown follow state {value!r}") from exc
