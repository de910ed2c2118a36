"""The difference between replayed and recorded ticks: command RMS per axis, state changes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from follow.core.types import VelocityCommand
from follow.replay.rows import ReplayRow

__all__ = ["AXES", "command_diff", "gimbal_command_diff", "state_diff", "transitions"]

AXES = ("forward_m_s", "right_m_s", "down_m_s", "yaw_rate_deg_s")
_LISTED = 50  # ticks listed by time in the summary (all are counted)


def _axis(command: VelocityCommand, axis: str) -> float:
    return float(getattr(command, axis))


def command_diff(rows: Sequence[ReplayRow], which: str) -> dict[str, Any]:
    """RMS and largest absolute difference per axis of ``command`` or ``safe_command``.

    Only ticks with a recorded reference count. ``exact_ticks`` counts ticks where all
    four axes are bit-for-bit equal.
    """
    pairs = [
        (getattr(r.replayed, which), getattr(r.recorded, which))
        for r in rows
        if r.recorded is not None
    ]
    out: dict[str, Any] = {"ticks": len(pairs)}
    exact = sum(1 for a, b in pairs if a == b)
    out["exact_ticks"] = exact
    out["differing_ticks"] = len(pairs) - exact
    for axis in AXES:
        deltas = [_axis(a, axis) - _axis(b, axis) for a, b in pairs]
        deltas = [d for d in deltas if math.isfinite(d)]
        rms = math.sqrt(sum(d * d for d in deltas) / len(deltas)) if deltas else None
        out[axis] = {
            "rms": rms,
            "max_abs": max((abs(d) for d in deltas), default=None),
        }
    return out


def gimbal_command_diff(rows: Sequence[ReplayRow]) -> dict[str, Any]:
    """The gimbal's rates replayed against recorded: ticks where one pointed the gimbal
    and the other did not, and the largest absolute difference per axis (deg/s) where
    both did."""
    compared = [r for r in rows if r.recorded is not None]
    both = [
        (r.replayed.gimbal_command, r.recorded.gimbal_command)
        for r in compared
        if r.recorded is not None
        and r.replayed.gimbal_command is not None
        and r.recorded.gimbal_command is not None
    ]
    either = sum(
        1
        for r in compared
        if r.recorded is not None
        and (r.replayed.gimbal_command is None) != (r.recorded.gimbal_command is None)
    )
    out: dict[str, Any] = {"ticks_pointed": len(both), "pointed_differs_ticks": either}
    for axis in ("pitch_rate_deg_s", "yaw_rate_deg_s"):
        deltas = [abs(getattr(a, axis) - getattr(b, axis)) for a, b in both]
        out[axis] = {"max_abs": max(deltas, default=None)}
    return out


def state_diff(rows: Sequence[ReplayRow]) -> dict[str, Any]:
    """Ticks (and their tracker frames) where the replayed state is not the recorded one."""
    compared = [r for r in rows if r.recorded is not None]
    differing = [r for r in compared if r.state_differs]
    sending = sum(
        1 for r in compared if r.recorded is not None and r.recorded.sending != r.replayed.sending
    )
    return {
        "ticks_compared": len(compared),
        "ticks_differing": len(differing),
        "sending_differs_ticks": sending,
        "first_differing_t_rel_s": differing[0].t_rel_s if differing else None,
        "differing": [
            {
                "tick": r.index,
                "t_rel_s": round(r.t_rel_s, 4),
                "frame_index": r.frame_index,
                "camera_frame_index": r.camera_frame_index,
                "recorded": r.recorded.state.value if r.recorded else None,
                "replayed": r.replayed.state.value,
            }
            for r in differing[:_LISTED]
        ],
        "differing_frames": sorted(
            {r.camera_frame_index for r in differing if r.camera_frame_index is not None}
        )[:_LISTED],
    }


def transitions(rows: Sequence[ReplayRow], recorded: bool) -> list[dict[str, Any]]:
    """State changes tick to tick (replayed or recorded), with their relative times."""
    out: list[dict[str, Any]] = []
    last = None
    for r in rows:
        if recorded and r.recorded is None:
            continue
        state = r.recorded.state if recorded and r.recorded else r.replayed.state
        if state != last:
            out.append({"t_rel_s": round(r.t_rel_s, 4), "state": state.value})
            last = state
    return out
