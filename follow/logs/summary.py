"""A short, JSON-ready summary of a FlightLog (what ``follow log-info`` prints)."""

from __future__ import annotations

import dataclasses
from typing import Any

from follow.logs.model import FlightLog

__all__ = ["summarize"]


def _rounded(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(float(value), digits)


def summarize(log: FlightLog, top_messages: int = 10) -> dict[str, Any]:
    """The headline facts: counts, span, modes, altitude and speed, armed, setpoints, damage."""
    alt = log.relative_alt_range_m
    counts = sorted(log.message_counts.items(), key=lambda kv: (-kv[1], kv[0]))
    return {
        "path": str(log.path),
        "format": log.format.value,
        "vehicle_type": log.vehicle_type,
        "autopilot": log.autopilot,
        "system_id": log.system_id,
        "messages": log.message_total,
        "message_types": len(log.message_counts),
        "top_messages": dict(counts[:top_messages]),
        "time_base": log.time_base,
        "start_time_s": round(log.start_time_s, 6),
        "duration_s": round(log.duration_s, 3),
        "modes": [{"t_s": round(m.t_s, 3), "mode": m.mode} for m in log.modes],
        "relative_alt_range_m": None if alt is None else [round(alt[0], 3), round(alt[1], 3)],
        "max_horizontal_speed_m_s": _rounded(log.max_horizontal_speed_m_s),
        "armed_intervals_s": [
            [round(a.start_s, 3), round(a.end_s, 3)] for a in log.armed_intervals
        ],
        "setpoints": len(log.setpoints),
        "track_points": {
            "global": 0 if log.global_track is None else len(log.global_track),
            "local": 0 if log.local_track is None else len(log.local_track),
            "attitude": 0 if log.attitude_track is None else len(log.attitude_track),
        },
        "damage": dataclasses.asdict(log.damage) | {"any": log.damage.any},
    }
