"""Operator events: what an operator (or the app's own policy) did, as the pipeline takes it.

The live app turns every accepted command (select, cancel, engage, disengage, hold, set;
from MQTT, the page or the ground station), its own holds and a watchdog trip into an
:class:`OperatorEvent`, records it, and hands it to ``FollowStep.operate``. ``follow
replay`` reads the same events back from the recording (:func:`recorded_events`) and
hands them to the same method at their recorded times: one handler for both.

Actions: ``select`` (fields ``frame_index``, ``box_xywh_px``; the tracker's init is the
app's), ``cancel``, ``engage``, ``disengage`` (``why``: the transition's reason, e.g. the
shutdown's), ``hold`` (``reason``), ``watchdog_trip``, ``set`` (``params``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from follow.safety.actions import Action

__all__ = ["OPERATOR_ACTIONS", "OperatorEvent", "OperatorOutcome", "recorded_events"]

OPERATOR_ACTIONS = ("select", "cancel", "engage", "disengage", "hold", "watchdog_trip", "set")


@dataclass(frozen=True)
class OperatorEvent:
    """One operator action at ``t_s`` (the time the supervisor is given)."""

    t_s: float
    action: str
    fields: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class OperatorOutcome:
    """Whether the pipeline took the event, why, and the flight-link actions it asks for."""

    accepted: bool
    reason: str
    actions: tuple[Action, ...] = ()


def recorded_events(events: Sequence[dict[str, Any]]) -> tuple[list[OperatorEvent], int]:
    """The ``operator`` events of a recording in time order, and the count of malformed
    ones skipped (no time, no action)."""
    out: list[OperatorEvent] = []
    bad = 0
    for event in events:
        if event.get("kind") != "operator":
            continue
        t_s, action = event.get("t_s"), event.get("action")
        if (
            not isinstance(t_s, (int, float))
            or isinstance(t_s, bool)
            or not isinstance(action, str)
        ):
            bad += 1
            continue
        rest = {k: v for k, v in event.items() if k not in ("t_s", "t_unix_s", "kind", "action")}
        out.append(OperatorEvent(float(t_s), action, rest))
    out.sort(key=lambda e: e.t_s)  # stable: equal times keep the file's order
    return out, bad
