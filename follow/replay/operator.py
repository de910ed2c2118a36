"""Operator actions of a recording, applied to a replay pipeline at their recorded times."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from follow.config import ConfigError
from follow.replay.pipeline import ReplayPipeline

__all__ = ["OperatorAction", "OperatorTimeline", "operator_actions"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OperatorAction:
    """One recorded ``operator`` event."""

    t_s: float
    action: str  # select, cancel, engage, disengage, watchdog_trip, set
    fields: dict[str, Any]


def operator_actions(events: Sequence[dict[str, Any]]) -> tuple[list[OperatorAction], int]:
    """The operator events in time order, and the count of malformed ones skipped."""
    out: list[OperatorAction] = []
    bad = 0
    for event in events:
        if event.get("kind") != "operator":
            continue
        t_s, action = event.get("t_s"), event.get("action")
        if not isinstance(t_s, (int, float)) or not isinstance(action, str):
            bad += 1
            continue
        rest = {k: v for k, v in event.items() if k not in ("t_s", "t_unix_s", "kind", "action")}
        out.append(OperatorAction(float(t_s), action, rest))
    out.sort(key=lambda a: a.t_s)  # stable: equal times keep the file's order
    return out, bad


@dataclass
class OperatorTimeline:
    """Applies each action once the replay reaches its time.

    ``on_select(action)`` (the tracker's init on the recorded frame) and ``on_cancel``
    let an image tracker follow the selections.
    """

    actions: list[OperatorAction]
    pipeline: ReplayPipeline
    on_select: Callable[[OperatorAction], None] | None = None
    on_cancel: Callable[[], None] | None = None
    applied: list[dict[str, Any]] = field(default_factory=list)
    _next: int = 0

    def apply_until(self, t_s: float, t0_s: float) -> None:
        """Apply every action recorded before ``t_s`` (``t0_s``: the replay's time zero)."""
        while self._next < len(self.actions) and self.actions[self._next].t_s < t_s:
            self._apply(self.actions[self._next], t0_s)
            self._next += 1

    def apply_rest(self, t0_s: float) -> None:
        """Apply what is left (the shutdown's disengage after the last tick)."""
        self.apply_until(float("inf"), t0_s)

    def _apply(self, a: OperatorAction, t0_s: float) -> None:
        p = self.pipeline
        result: Any = None
        if a.action == "select":
            result = p.select(a.t_s)
            if result and self.on_select is not None:
                self.on_select(a)
        elif a.action == "cancel":
            p.cancel(a.t_s)
            if self.on_cancel is not None:
                self.on_cancel()
        elif a.action == "engage":
            result = p.engage(a.t_s)
        elif a.action == "disengage":
            p.disengage(a.t_s)
        elif a.action == "hold":
            p.hold(a.t_s, str(a.fields.get("reason", "recorded hold")))
        elif a.action == "watchdog_trip":
            p.watchdog_trip(a.t_s)
        elif a.action == "set":
            params = a.fields.get("params") or {}
            for name, value in dict(params).items():
                try:
                    p.set_param(a.t_s, str(name), value)
                except (ConfigError, ValueError, TypeError) as exc:
                    _log.warning("recorded set %s=%r not applied: %s", name, value, exc)
        else:
            result = "unknown action: ignored"
        entry: dict[str, Any] = {
            "t_rel_s": round(a.t_s - t0_s, 4),
            "action": a.action,
            "state_after": p.state.value,
        }
        if a.action == "engage":
            entry["recorded_accepted"] = a.fields.get("accepted")
            entry["replayed_accepted"] = result
        elif result is not None:
            entry["result"] = result
        self.applied.append(entry)
