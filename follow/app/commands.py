"""Operator commands (from MQTT) applied to a running ``FollowApp``.

Each command returns ``(accepted, reason)``; a rejected command changes no state.
"""

from __future__ import annotations

import asyncio
import copy
import logging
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
from follow.types import FollowState

if TYPE_CHECKING:
    from follow.app.runtime import FollowApp

__all__ = ["auto_select", "command_loop", "handle_command", "validate_set_params"]

_log = logging.getLogger(__name__)

_SELECT_MAX_AGE_S = 2.0


async def handle_command(app: FollowApp, command: Command) -> tuple[bool, str]:
    """Apply one validated command; ``(accepted, reason)``."""
    if isinstance(command, SelectCommand):
        return await _select(app, command)
    if isinstance(command, CancelCommand):
        return await app.cancel_and_stop()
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


async def auto_select(app: FollowApp) -> None:
    """The demo's operator: select the scenario's target, then engage when allowed."""
    assert app.source is not None and app.pump is not None
    truth_for = getattr(app.source, "truth_for", None)
    if truth_for is None:
        _log.warning("auto-select needs the sim camera; waiting for an operator instead")
        return
    while True:
        frame = app.pump.latest
        truth = truth_for(frame.index) if frame is not None else None
        box = getattr(truth, "box_xywh_px", None)
        if box is not None and getattr(truth, "visible_fraction", 0.0) > 0.8:
            ok, reason = await app.select_and_wait(box, frame)
            _log.info("auto-select: %s", reason)
            if ok:
                break
        await asyncio.sleep(0.1)
    if not app.options.auto_engage:
        return
    while app.supervisor.state == FollowState.TRACKING:
        blocker = app.supervisor.engage_blocker(app.clock())
        if blocker is None:
            ok, reason = await app.engage()
            _log.info("auto-engage: %s", reason)
            if ok:
                return
        await asyncio.sleep(0.1)


async def command_loop(app: FollowApp) -> None:
    from follow.app.commands import handle_command
    from follow.mqtt.commands import SetCommand

    while True:
        command = await app.mqtt.next_command(timeout_s=0.5)
        if command is None:
            continue
        if app.recorder is not None:
            app.recorder.record_mqtt("in", command.name, repr(command))
        accepted, reason = await handle_command(app, command)
        if accepted and isinstance(command, SetCommand):
            app._record_operator("set", params=dict(command.params))
        if accepted:
            await app.mqtt.accept(command)
        else:
            await app.mqtt.reject(command, reason)
        if app.recorder is not None:
            app.recorder.record_mqtt("out", "reply", {"accepted": accepted, "reason": reason})
