"""What the app's loops share: the newest telemetry, track, estimate and command."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from follow.core.types import TargetEstimate, Telemetry, TrackUpdate, VelocityCommand

__all__ = ["LiveState"]


@dataclass
class LiveState:
    """Touched on the event loop only; the watchdog thread hands its outcome over with
    ``call_soon_threadsafe``."""

    telemetry: Telemetry = field(default_factory=Telemetry)
    estimate: TargetEstimate | None = None
    estimate_frame_s: float | None = None
    track: TrackUpdate | None = None
    raw_command: VelocityCommand = field(default_factory=VelocityCommand)
    command: VelocityCommand = field(default_factory=VelocityCommand)
    sending: bool = False
    last_frame_s: float = -math.inf
