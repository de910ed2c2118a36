"""Outgoing payloads: replies, state, availability and preview (schema in docs/mqtt.md)."""

from __future__ import annotations

import base64
import json
import math
from enum import Enum
from typing import Any

from follow.mqtt.commands import SCHEMA_VERSION

__all__ = [
    "availability_payload",
    "preview_payload",
    "reply_payload",
    "state_payload",
    "to_json_safe",
]


def to_json_safe(value: Any) -> Any:
    """Convert to plain JSON types: enums to their value, tuples to lists, non-finite to null."""
    if isinstance(value, Enum):
        return to_json_safe(value.value)
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): to_json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json_safe(v) for v in value]
    if hasattr(value, "item"):  # numpy scalars
        return to_json_safe(value.item())
    if hasattr(value, "tolist"):  # numpy arrays
        return to_json_safe(value.tolist())
    return str(value)


def _dump(body: dict[str, Any]) -> bytes:
    return json.dumps(body, separators=(",", ":"), allow_nan=False).encode("utf-8")


def reply_payload(
    request_id: str | None,
    command: str | None,
    accepted: bool,
    reason: str | None,
    ts: float,
    error: str | None = None,
) -> bytes:
    """The reply to one command: ``status`` is ``accepted`` or ``rejected`` (with ``reason``)."""
    return _dump(
        {
            "v": SCHEMA_VERSION,
            "request_id": request_id,
            "command": command,
            "status": "accepted" if accepted else "rejected",
            "reason": reason,
            "error": error,
            "ts": ts,
        }
    )


def state_payload(state: dict[str, Any], ts: float) -> bytes:
    """The retained state: the app's dict plus ``v`` and ``ts``."""
    body = {"v": SCHEMA_VERSION, "ts": ts}
    body.update({k: v for k, v in to_json_safe(state).items() if k not in ("v", "ts")})
    return _dump(body)


def availability_payload(online: bool, ts: float | None = None) -> bytes:
    """``{"v":1, "status": "online"|"offline", "ts": ...}``; ``ts`` null in the last will."""
    return _dump({"v": SCHEMA_VERSION, "status": "online" if online else "offline", "ts": ts})


def preview_payload(
    jpeg: bytes, frame_ts: float, width_px: int, height_px: int, ts: float
) -> bytes:
    """A JPEG preview, base64 in JSON, with the time and size of the frame it shows."""
    return _dump(
        {
            "v": SCHEMA_VERSION,
            "ts": ts,
            "frame_ts": frame_ts,
            "width_px": int(width_px),
            "height_px": int(height_px),
            "jpeg_b64": base64.b64encode(jpeg).decode("ascii"),
        }
    )
