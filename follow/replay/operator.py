"""A recording's operator events, applied to the replay's step at their recorded times.

The events are the ones the live app recorded (``follow.pipeline.operator``), and they go
to ``FollowStep.operate``, the handler the live app used: the replay has no operator code
of its own. ``on_select`` (the image tracker's init on the recorded frame) and
``on_cancel`` let a re-run tracker follow the selections.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from follow.config import ConfigError
from follow.pipeline.operator import OperatorEvent
from follow.pipeline.step import FollowStep

__all__ = ["OperatorTimeline"]

_log = logging.getLogger(__name__)


@dataclass
class OperatorTimeline:
    """Applies each event once the replay reaches its time."""

    events: list[OperatorEvent]
    step: FollowStep
    on_select: Callable[[OperatorEvent], None] | None = None
    on_cancel: Callable[[], None] | None = None
    applied: list[dict[str, Any]] = field(default_factory=list)
    _next: int = 0

    def apply_until(self, t_s: float, t0_s: float) -> None:
        """Apply every event recorded before ``t_s`` (``t0_s``: the replay's time zero)."""
        while self._next < len(self.events) and self.events[self._next].t_s < t_s:
            self._apply(self.events[self._next], t0_s)
            self._next += 1

    def apply_rest(self, t0_s: float) -> None:
        """Apply what is left (the shutdown's disengage after the last tick)."""
        self.apply_until(float("inf"), t0_s)

    def _apply(self, event: OperatorEvent, t0_s: float) -> None:
        entry: dict[str, Any] = {"t_rel_s": round(event.t_s - t0_s, 4), "action": event.action}
        try:
            outcome = self.step.operate(event)
        except (ConfigError, ValueError, TypeError) as exc:  # a recorded set out of bounds
            _log.warning("recorded %s not applied: %s", event.action, exc)
            entry["result"] = f"not applied: {exc}"
        else:
            if event.action == "select" and outcome.accepted and self.on_select is not None:
                self.on_select(event)
            elif event.action == "cancel" and self.on_cancel is not None:
                self.on_cancel()
            if event.action == "engage":
                entry["recorded_accepted"] = event.fields.get("accepted")
                entry["replayed_accepted"] = outcome.accepted
            elif not outcome.accepted:
                entry["result"] = outcome.reason
        entry["state_after"] = self.step.state.value
        self.applied.append(entry)
