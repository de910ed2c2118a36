"""The controller parameters the operator page offers as inputs, with their bounds.

The bounds are the config's own (``follow.config.controller``), narrowed by the safety
envelope for the follow height and distance, so that the page offers only values the
``set`` command accepts.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel

from follow.config.controller import ControllerConfig
from follow.config.safety import SafetyConfig

__all__ = ["PAGE_PARAMS", "ParamInput", "param_inputs"]

PAGE_PARAMS = (
    "follow_distance_m",
    "follow_height_m",
    "yaw.kp_per_s",
    "yaw.ki_per_s2",
    "yaw.kd",
    "forward.kp_per_s",
    "forward.ki_per_s2",
    "forward.kd",
    "vertical.kp_per_s",
    "vertical.ki_per_s2",
    "vertical.kd",
)
"""Follow distance and height, and the PID gains of each axis."""


@dataclass(frozen=True)
class ParamInput:
    """One input on the page: its dotted name, value and inclusive bounds."""

    name: str
    value: float
    min: float | None
    max: float | None
    description: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return asdict(self)


def _field(model: type[BaseModel], dotted: str) -> tuple[Any, type[BaseModel]]:
    *heads, last = dotted.split(".")
    for head in heads:
        annotation = model.model_fields[head].annotation
        assert isinstance(annotation, type) and issubclass(annotation, BaseModel)
        model = annotation
    return model.model_fields[last], model


def _bounds(info: Any) -> tuple[float | None, float | None]:
    low, high = None, None
    for item in info.metadata:
        if isinstance(item, Ge):
            low = float(item.ge)  # type: ignore[arg-type]
        elif isinstance(item, Gt):
            low = math.nextafter(float(item.gt), math.inf)  # type: ignore[arg-type]
        elif isinstance(item, Le):
            high = float(item.le)  # type: ignore[arg-type]
        elif isinstance(item, Lt):
            high = math.nextafter(float(item.lt), -math.inf)  # type: ignore[arg-type]
    return low, high


def param_inputs(config: ControllerConfig, safety: SafetyConfig | None) -> list[ParamInput]:
    """The page's inputs for the running controller's ``config``."""
    data = config.model_dump()
    out = []
    for name in PAGE_PARAMS:
        info, _ = _field(ControllerConfig, name)
        low, high = _bounds(info)
        if safety is not None and name == "follow_height_m":
            low = max(low or -math.inf, safety.min_height_m)
            high = min(high if high is not None else math.inf, safety.max_height_m)
        if safety is not None and name == "follow_distance_m":
            below = math.nextafter(safety.max_target_distance_m, -math.inf)
            high = min(high if high is not None else math.inf, below)
        value: Any = data
        for part in name.split("."):
            value = value[part]
        out.append(ParamInput(name, float(value), low, high, info.description or ""))
    return out
