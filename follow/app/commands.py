"""Operator commands (from MQTT) applied to a running ``FollowApp``.

Each command returns ``(accepted, reason)``; a rejected command changes no state.
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any

from follow.config import ConfigError
from follow.mqtt.commands import (
    CancelCommand,
    Command,
    DisengageCommand,
    EngageCommand,
    SelectCommand,
    SetCommand,
)

if TYPE_CHECKING:
    from follow.app.runtime import FollowApp

__all__ = ["handle_command", "validate_set_params"]

_SELECT_MAX_AGE_S = 2.0


async def handle_command(app: FollowApp, command: Command) -> tuple[bool, str]:
    """Apply one validated command; ``(accepted, reason)``."""
    if isinstance(command, SelectCommand):
        return await _select(app, command)
    if isinstance(command, CancelCommand):
        accepted, reason, actions = app.cancel()
        await app._execute(actions)
        app._drain_transitions()
        return accepted, reason
    if isinstance(command, EngageCommand):
        return await app.engage()
    if isinstance(command, DisengageCommand):
        return await app.disengage()
    if isinstance(command, SetCommand):
        return _set(app, command)
    return False, f"unknown command {type(command).__name__}"


async def _select(app: FollowApp, command: SelectCommand) -> tuple[bool, str]:
    assert app.pump is not None
    frame = None
    if command.frame_ts is not None:
        t_capture = app.mqtt.monotonic_of(command.frame_ts)
        frame = app.pump.frame_near(t_capture)
        if frame is None or abs(frame.t_capture_s - t_capture) > _SELECT_MAX_AGE_S:
            return False, "the frame named by frame_ts is no longer kept"
    latest = frame or app.pump.latest
    if latest is None:
        return False, "no camera frame yet"
    box = command.box_xywh_px(latest.width_px, latest.height_px)
    return await app.select_and_wait(box, latest)


def validate_set_params(app: FollowApp, params: dict[str, Any]) -> str | None:
    """Check every parameter against the controller's bounds without applying any."""
    trial = copy.deepcopy(app.controller)  # the running controller is not touched
    try:
        for name, value in params.items():
            if isinstance(value, float) and not math.isfinite(value):
                return f"{name}: value must be finite"
            trial.set_param(name, value)
    except ConfigError as exc:
        issue = exc.issues[0] if exc.issues else None
        return f"{issue.field}: {issue.reason}" if issue else str(exc)
    except (KeyError, ValueError, TypeError) as exc:
        return str(exc)
    return None


def _set(app: FollowApp, command: SetCommand) -> tuple[bool, str]:
    reason = validate_set_params(app, command.as_dict())
    if reason is not None:
        return False, reason
    for name, value in command.params:
        app.controller.set_param(name, value)
    return True, "set " + ", ".join(f"{k}={v}" for k, v in command.params)
