"""Operator commands: frozen values and the pure parser that validates them.

``parse_command`` turns one MQTT message (the topic suffix after ``cmd/``, the raw
payload, its retain flag and the receive time) into a command object or a
``CommandError`` that names what was wrong. It never raises on bad input. The wire
format is documented in docs/mqtt.md (schema version ``SCHEMA_VERSION``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

__all__ = [
    "DEFAULT_MAX_PAYLOAD_BYTES",
    "DEFAULT_STALE_COMMAND_S",
    "SCHEMA_VERSION",
    "CancelCommand",
    "Command",
    "CommandError",
    "CommandErrorKind",
    "DisengageCommand",
    "EngageCommand",
    "HoldCommand",
    "SelectCommand",
    "SelectionKind",
    "SetCommand",
    "parse_command",
]

SCHEMA_VERSION = 1
DEFAULT_MAX_PAYLOAD_BYTES = 4096
DEFAULT_STALE_COMMAND_S = 2.0
FUTURE_TOLERANCE_S = 1.0
MAX_REQUEST_ID_CHARS = 64
MAX_SET_PARAMS = 32
MAX_PARAM_NAME_CHARS = 64
MAX_PARAM_STRING_CHARS = 64

_REQUEST_ID_RE = re.compile(r"^[A-Za-z0-9._:\-]+$")
_PARAM_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*(\.[a-z][a-z0-9_]*)*$")

ParamValue = float | bool | str


class CommandErrorKind(str, Enum):
    """Why a command message was refused (one value per check)."""

    OVERSIZED = "oversized"
    EMPTY = "empty"
    NOT_UTF8 = "not_utf8"
    MALFORMED_JSON = "malformed_json"
    NOT_OBJECT = "not_object"
    MISSING_VERSION = "missing_version"
    BAD_VERSION = "bad_version"
    MISSING_REQUEST_ID = "missing_request_id"
    BAD_REQUEST_ID = "bad_request_id"
    RETAINED = "retained"
    UNKNOWN_COMMAND = "unknown_command"
    UNKNOWN_FIELD = "unknown_field"
    MISSING_FIELD = "missing_field"
    CONFLICTING_FIELDS = "conflicting_fields"
    WRONG_TYPE = "wrong_type"
    NOT_FINITE = "not_finite"
    OUT_OF_RANGE = "out_of_range"
    STALE = "stale"
    FROM_FUTURE = "from_future"
    REJECTED_PARAM = "rejected_param"
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad_signature"
    REPLAYED = "replayed"


@dataclass(frozen=True)
class CommandError:
    """A refused command: the reason in words, and what could be read of the message."""

    kind: CommandErrorKind
    reason: str
    command: str | None = None
    request_id: str | None = None

    @property
    def should_reply(self) -> bool:
        """Whether a reply is sent: always, except a retained message with no readable id."""
        return not (self.kind is CommandErrorKind.RETAINED and self.request_id is None)


class SelectionKind(str, Enum):
    """What a select command carries."""

    BOX = "box"
    POINT = "point"


@dataclass(frozen=True)
class SelectCommand:
    """Select a target by a box ``(x, y, w, h)`` or a point ``(x, y)``.

    Coordinates are pixels from the top-left corner, or fractions 0..1 of the image
    width and height when ``normalized``. ``frame_ts`` is the time of the frame the
    operator looked at (same clock as ``now_s`` of the parser), if given.
    """

    request_id: str
    kind: SelectionKind
    coords: tuple[float, ...]
    normalized: bool
    frame_ts: float | None = None
    name: str = "select"

    def box_xywh_px(
        self, width_px: int, height_px: int, point_box_px: float = 64.0
    ) -> tuple[float, float, float, float]:
        """The selection as a pixel box in an image of the given size.

        A point becomes a square of ``point_box_px`` centred on it; the result is
        clipped to the image.
        """
        sx, sy = (float(width_px), float(height_px)) if self.normalized else (1.0, 1.0)
        if self.kind is SelectionKind.BOX:
            x, y, w, h = self.coords
            x, y, w, h = x * sx, y * sy, w * sx, h * sy
        else:
            cx, cy = self.coords[0] * sx, self.coords[1] * sy
            half = point_box_px / 2.0
            x, y, w, h = cx - half, cy - half, point_box_px, point_box_px
        x0, y0 = max(0.0, x), max(0.0, y)
        x1, y1 = min(float(width_px), x + w), min(float(height_px), y + h)
        return (x0, y0, max(0.0, x1 - x0), max(0.0, y1 - y0))


@dataclass(frozen=True)
class CancelCommand:
    """Drop the target (back to IDLE)."""

    request_id: str
    name: str = "cancel"


@dataclass(frozen=True)
class EngageCommand:
    """Start following the confirmed target."""

    request_id: str
    name: str = "engage"


@dataclass(frozen=True)
class DisengageCommand:
    """Stop following (HOLD); the tracker keeps the target."""

    request_id: str
    name: str = "disengage"


@dataclass(frozen=True)
class HoldCommand:
    """Stop following and hold the vehicle where it is (HOLD); re-engage to go on."""

    request_id: str
    name: str = "hold"


@dataclass(frozen=True)
class SetCommand:
    """Set runtime parameters: ``params`` is a sorted tuple of ``(name, value)`` pairs."""

    request_id: str
    params: tuple[tuple[str, ParamValue], ...]
    name: str = "set"

    def as_dict(self) -> dict[str, ParamValue]:
        """The parameters as a fresh dict."""
        return dict(self.params)


Command = (
    SelectCommand | CancelCommand | EngageCommand | DisengageCommand | HoldCommand | SetCommand
)

_COMMON_FIELDS = frozenset({"v", "request_id", "auth"})  # auth: follow.mqtt.signing
_SELECT_TARGET_FIELDS = ("box_px", "box_norm", "point_px", "point_norm")
_ALLOWED_FIELDS: dict[str, frozenset[str]] = {
    "select": _COMMON_FIELDS | frozenset(_SELECT_TARGET_FIELDS) | {"frame_ts"},
    "cancel": _COMMON_FIELDS,
    "engage": _COMMON_FIELDS,
    "disengage": _COMMON_FIELDS,
    "hold": _COMMON_FIELDS,
    "set": _COMMON_FIELDS | {"params"},
}


class _Refused(Exception):
    """Internal: carries a refusal out of the field checks."""

    def __init__(self, kind: CommandErrorKind, reason: str) -> None:
        super().__init__(reason)
        self.kind = kind
        self.reason = reason


def parse_command(
    topic_suffix: str,
    payload: bytes,
    retained: bool,
    now_s: float,
    *,
    max_payload_bytes: int = DEFAULT_MAX_PAYLOAD_BYTES,
    stale_command_s: float = DEFAULT_STALE_COMMAND_S,
    frame_size_px: tuple[int, int] | None = None,
    authenticate: Callable[[dict[str, Any]], tuple[str, str] | None] | None = None,
) -> Command | CommandError:
    """Validate one command message; return the command or the reason it was refused.

    ``topic_suffix`` is the part after ``<prefix>/<vehicle_id>/cmd/`` (``select``, ...).
    ``now_s`` is the receive time on the clock that ``frame_ts`` uses. Where
    ``frame_size_px`` (width, height) is given, pixel boxes and points must lie in it.
    ``authenticate`` (``follow.mqtt.signing.CommandVerifier.check`` bound to the topic)
    judges the signature of a well-formed command before its fields are read; it returns
    None or ``(kind, reason)`` with kind ``unsigned``, ``bad_signature``, ``stale`` or
    ``replayed``.
    """
    command = topic_suffix if topic_suffix in _ALLOWED_FIELDS else None
    body, refusal = _decode(payload, max_payload_bytes)
    if retained:
        request_id = _readable_request_id(body) if isinstance(body, dict) else None
        return CommandError(
            CommandErrorKind.RETAINED,
            "retained command ignored: commands must be published without the retain flag",
            command,
            request_id,
        )
    if refusal is not None:
        return CommandError(refusal.kind, refusal.reason, command)
    if not isinstance(body, dict):
        return CommandError(
            CommandErrorKind.NOT_OBJECT,
            f"payload must be a JSON object, got {_json_type(body)}",
            command,
        )
    request_id = _readable_request_id(body)
    try:
        _check_version(body)
        request_id = _check_request_id(body)
        if command is None:
            raise _Refused(
                CommandErrorKind.UNKNOWN_COMMAND,
                f"unknown command {topic_suffix!r}; expected one of "
                + ", ".join(sorted(_ALLOWED_FIELDS)),
            )
        unknown = sorted(set(body) - _ALLOWED_FIELDS[command])
        if unknown:
            raise _Refused(
                CommandErrorKind.UNKNOWN_FIELD,
                f"unknown field(s) {', '.join(map(repr, unknown))} for {command}",
            )
        if authenticate is not None:
            auth_refusal = authenticate(body)
            if auth_refusal is not None:
                raise _Refused(CommandErrorKind(auth_refusal[0]), auth_refusal[1])
        return _build(command, body, request_id, now_s, stale_command_s, frame_size_px)
    except _Refused as refused:
        return CommandError(refused.kind, refused.reason, command, request_id)


def _decode(payload: bytes, max_payload_bytes: int) -> tuple[Any, _Refused | None]:
    """Size, UTF-8 and JSON checks; returns the decoded body or the refusal."""
    if len(payload) > max_payload_bytes:
        return None, _Refused(
            CommandErrorKind.OVERSIZED,
            f"payload is {len(payload)} bytes, over the {max_payload_bytes}-byte limit",
        )
    if not payload.strip():
        return None, _Refused(CommandErrorKind.EMPTY, "empty payload")
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, _Refused(CommandErrorKind.NOT_UTF8, f"payload is not UTF-8 (byte {exc.start})")
    try:
        return json.loads(text, parse_constant=_reject_constant), None
    except _Refused as refused:
        return None, refused
    except (json.JSONDecodeError, RecursionError) as exc:
        return None, _Refused(CommandErrorKind.MALFORMED_JSON, f"malformed JSON: {exc}")


def _reject_constant(name: str) -> Any:
    raise _Refused(CommandErrorKind.NOT_FINITE, f"{name} is not allowed: numbers must be finite")


def _json_type(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    return "object"


def _readable_request_id(body: dict[str, Any]) -> str | None:
    value = body.get("request_id")
    if not isinstance(value, str) or not 0 < len(value) <= MAX_REQUEST_ID_CHARS:
        return None
    return value if _REQUEST_ID_RE.match(value) else None


def _check_version(body: dict[str, Any]) -> None:
    if "v" not in body:
        raise _Refused(
            CommandErrorKind.MISSING_VERSION, f'missing field "v" (schema version {SCHEMA_VERSION})'
        )
    version = body["v"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise _Refused(
            CommandErrorKind.WRONG_TYPE, f'field "v" must be an integer, got {_json_type(version)}'
        )
    if version != SCHEMA_VERSION:
        raise _Refused(
            CommandErrorKind.BAD_VERSION,
            f"unsupported schema version {version}; this vehicle speaks v{SCHEMA_VERSION}",
        )


def _check_request_id(body: dict[str, Any]) -> str:
    if "request_id" not in body:
        raise _Refused(CommandErrorKind.MISSING_REQUEST_ID, 'missing field "request_id"')
    value = body["request_id"]
    if not isinstance(value, str):
        raise _Refused(
            CommandErrorKind.WRONG_TYPE,
            f'field "request_id" must be a string, got {_json_type(value)}',
        )
    if not 0 < len(value) <= MAX_REQUEST_ID_CHARS or not _REQUEST_ID_RE.match(value):
        raise _Refused(
            CommandErrorKind.BAD_REQUEST_ID,
            f'field "request_id" must be 1..{MAX_REQUEST_ID_CHARS} characters of '
            "letters, digits and . _ : -",
        )
    return value


def _build(
    command: str,
    body: dict[str, Any],
    request_id: str,
    now_s: float,
    stale_command_s: float,
    frame_size_px: tuple[int, int] | None,
) -> Command:
    if command == "select":
        return _build_select(body, request_id, now_s, stale_command_s, frame_size_px)
    if command == "set":
        return SetCommand(request_id, _check_params(body))
    if command == "cancel":
        return CancelCommand(request_id)
    if command == "engage":
        return EngageCommand(request_id)
    if command == "hold":
        return HoldCommand(request_id)
    return DisengageCommand(request_id)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Refused(
            CommandErrorKind.WRONG_TYPE, f"{name} must be a number, got {_json_type(value)}"
        )
    try:
        result = float(value)
    except OverflowError:
        result = math.inf
    if not math.isfinite(result):
        raise _Refused(CommandErrorKind.NOT_FINITE, f"{name} must be finite")
    return result


def _number_list(name: str, value: Any, length: int) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise _Refused(
            CommandErrorKind.WRONG_TYPE,
            f"{name} must be an array of {length} numbers, got {_json_type(value)}",
        )
    if len(value) != length:
        raise _Refused(
            CommandErrorKind.WRONG_TYPE,
            f"{name} must have {length} numbers, got {len(value)}",
        )
    return tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(value))


def _build_select(
    body: dict[str, Any],
    request_id: str,
    now_s: float,
    stale_command_s: float,
    frame_size_px: tuple[int, int] | None,
) -> SelectCommand:
    given = [f for f in _SELECT_TARGET_FIELDS if f in body]
    if not given:
        raise _Refused(
            CommandErrorKind.MISSING_FIELD,
            "select needs one of " + ", ".join(_SELECT_TARGET_FIELDS),
        )
    if len(given) > 1:
        raise _Refused(
            CommandErrorKind.CONFLICTING_FIELDS,
            f"select takes exactly one of box_px, box_norm, point_px, point_norm; got {given}",
        )
    field = given[0]
    kind = SelectionKind.BOX if field.startswith("box") else SelectionKind.POINT
    normalized = field.endswith("_norm")
    coords = _number_list(field, body[field], 4 if kind is SelectionKind.BOX else 2)
    _check_selection_range(field, kind, coords, normalized, frame_size_px)
    frame_ts = None
    if "frame_ts" in body:
        frame_ts = _number("frame_ts", body["frame_ts"])
        age_s = now_s - frame_ts
        if age_s > stale_command_s:
            raise _Refused(
                CommandErrorKind.STALE,
                f"stale select: frame_ts is {age_s:.2f} s old, "
                f"over the {stale_command_s:g} s bound",
            )
        if age_s < -FUTURE_TOLERANCE_S:
            raise _Refused(
                CommandErrorKind.FROM_FUTURE,
                f"frame_ts is {-age_s:.2f} s in the future: clocks disagree",
            )
    return SelectCommand(request_id, kind, coords, normalized, frame_ts)


def _check_selection_range(
    field: str,
    kind: SelectionKind,
    coords: tuple[float, ...],
    normalized: bool,
    frame_size_px: tuple[int, int] | None,
) -> None:
    if normalized:
        width, height = 1.0, 1.0
    elif frame_size_px is not None:
        width, height = float(frame_size_px[0]), float(frame_size_px[1])
    else:
        width, height = math.inf, math.inf
    x, y = coords[0], coords[1]
    if kind is SelectionKind.BOX:
        w, h = coords[2], coords[3]
        if w <= 0 or h <= 0:
            raise _Refused(CommandErrorKind.OUT_OF_RANGE, f"{field} width and height must be > 0")
        if x < 0 or y < 0 or x + w > width or y + h > height:
            limit = "0..1" if normalized else f"the {width:g}x{height:g} image"
            raise _Refused(CommandErrorKind.OUT_OF_RANGE, f"{field} must lie within {limit}")
    elif not (0 <= x <= width and 0 <= y <= height):
        limit = "0..1" if normalized else f"the {width:g}x{height:g} image"
        raise _Refused(CommandErrorKind.OUT_OF_RANGE, f"{field} must lie within {limit}")


def _check_params(body: dict[str, Any]) -> tuple[tuple[str, ParamValue], ...]:
    if "params" not in body:
        raise _Refused(CommandErrorKind.MISSING_FIELD, 'set needs field "params"')
    params = body["params"]
    if not isinstance(params, dict):
        raise _Refused(
            CommandErrorKind.WRONG_TYPE, f'"params" must be an object, got {_json_type(params)}'
        )
    if not params:
        raise _Refused(CommandErrorKind.MISSING_FIELD, '"params" is empty')
    if len(params) > MAX_SET_PARAMS:
        raise _Refused(CommandErrorKind.OUT_OF_RANGE, f'"params" has over {MAX_SET_PARAMS} entries')
    result: list[tuple[str, ParamValue]] = []
    for name, value in params.items():
        if len(name) > MAX_PARAM_NAME_CHARS or not _PARAM_NAME_RE.match(name):
            raise _Refused(
                CommandErrorKind.WRONG_TYPE,
                f"parameter name {name[:MAX_PARAM_NAME_CHARS]!r} is not a dotted lower_case name",
            )
        if isinstance(value, bool):
            result.append((name, value))
        elif isinstance(value, (int, float)):
            result.append((name, _number(f"params.{name}", value)))
        elif isinstance(value, str):
            if len(value) > MAX_PARAM_STRING_CHARS:
                raise _Refused(
                    CommandErrorKind.OUT_OF_RANGE,
                    f"params.{name} is over {MAX_PARAM_STRING_CHARS} characters",
                )
            result.append((name, value))
        else:
            raise _Refused(
                CommandErrorKind.WRONG_TYPE,
                f"params.{name} must be a number, boolean or string, got {_json_type(value)}",
            )
    return tuple(sorted(result))
