"""Operator commands applied to the running app, whichever way they came.

MQTT, the operator page (``follow.operator_ui``) and the ground station's camera protocol
all hand a validated command to one :class:`CommandHandler`. It runs commands one at a
time in arrival order, records each exchange, and keeps the reason of the last refusal
for the operator's displays. Each command returns ``(accepted, reason)``; a rejected
command changes no state.

The handler sees the app only through :class:`OperatorActions`, the narrow set of
operations an operator may ask for.
"""

from __future__ import annotations

import asyncio
import copy
import logging
import math
from collections.abc import Callable
from typing import Any, Protocol

from follow.config import ConfigError
from follow.control.controller import FollowController
from follow.core.cancellation import raise_if_cancel_requested
from follow.core.types import Frame
from follow.mqtt.commands import (
    CancelCommand,
    Command,
    DisengageCommand,
    EngageCommand,
    HoldCommand,
    SelectCommand,
    SetCommand,
)

__all__ = [
    "CommandHandler",
    "ExchangeRecorder",
    "OperatorActions",
    "command_loop",
    "frame_within",
    "validate_set_params",
]

_log = logging.getLogger(__name__)

_SELECT_MAX_AGE_S = 2.0

ExchangeRecorder = Callable[[str, str, str, Any], None]
"""``record(via, direction, topic, payload)``: one command in or one reply out."""


class OperatorActions(Protocol):
    """What an operator's command may do to the app (``FollowApp`` provides it)."""

    @property
    def controller(self) -> FollowController: ...

    def latest_frame(self) -> Frame | None: ...

    def frame_at_ts(self, frame_ts: float) -> Frame | None: ...

    async def select_and_wait(
        self, box_xywh_px: tuple[float, float, float, float], frame: Frame | None = None
    ) -> tuple[bool, str]: ...

    async def cancel_and_stop(self) -> tuple[bool, str]: ...

    async def engage(self) -> tuple[bool, str]: ...

    async def disengage(self) -> tuple[bool, str]: ...

    async def hold(self, reason: str) -> tuple[bool, str]: ...

    def set_params(self, params: dict[str, Any]) -> tuple[bool, str]: ...


def validate_set_params(controller: FollowController, params: dict[str, Any]) -> str | None:
    """Check every parameter against the controller's bounds without applying any."""
    trial = copy.deepcopy(controller)  # the running controller is not touched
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


class CommandHandler:
    """Applies validated commands to the app, one at a time, from every source."""

    def __init__(self, actions: OperatorActions, record: ExchangeRecorder | None = None) -> None:
        self._actions = actions
        self._record = record
        self._lock = asyncio.Lock()
        self.last_refusal = ""
        """``"<command>: <reason>"`` of the newest refused command (empty before any)."""

    def refused(self, command: str, reason: str) -> None:
        """Note a refusal made before the handler (a parse error, a read-only page)."""
        self.last_refusal = f"{command}: {reason}"

    async def apply(self, command: Command, via: str) -> tuple[bool, str]:
        """Run one command; ``via`` names its source (``mqtt``, ``ui``) in the recording."""
        async with self._lock:
            self._exchange(via, "in", command.name, repr(command))
            try:
                accepted, reason = await self._dispatch(command)
            except Exception as exc:  # a command must never take the app down
                _log.exception("%s command %s failed", via, command.name)
                accepted, reason = False, f"{type(exc).__name__}: {exc}"
            if not accepted:
                self.refused(command.name, reason)
            self._exchange(via, "out", "reply", {"accepted": accepted, "reason": reason})
            return accepted, reason

    async def _dispatch(self, command: Command) -> tuple[bool, str]:
        actions = self._actions
        if isinstance(command, SelectCommand):
            return await self._select(command)
        if isinstance(command, CancelCommand):
            return await actions.cancel_and_stop()
        if isinstance(command, EngageCommand):
            return await actions.engage()
        if isinstance(command, DisengageCommand):
            return await actions.disengage()
        if isinstance(command, HoldCommand):
            return await actions.hold("the operator asked to hold")
        if isinstance(command, SetCommand):
            return self._set(command)
        return False, f"unknown command {type(command).__name__}"

    async def _select(self, command: SelectCommand) -> tuple[bool, str]:
        frame = None
        if command.frame_ts is not None:
            frame = self._actions.frame_at_ts(command.frame_ts)
            if frame is None:
                return False, "the frame named by frame_ts is no longer kept"
        latest = frame or self._actions.latest_frame()
        if latest is None:
            return False, "no camera frame yet"
        box = command.box_xywh_px(latest.width_px, latest.height_px)
        return await self._actions.select_and_wait(box, latest)

    def _set(self, command: SetCommand) -> tuple[bool, str]:
        controller = self._actions.controller
        reason = validate_set_params(controller, command.as_dict())
        if reason is not None:
            return False, reason
        return self._actions.set_params(dict(command.params))

    def _exchange(self, via: str, direction: str, topic: str, payload: Any) -> None:
        if self._record is not None:
            self._record(via, direction, topic, payload)


def frame_within(frame: Frame | None, t_capture_s: float) -> Frame | None:
    """``frame`` if it was captured within the select window of ``t_capture_s``."""
    if frame is None or abs(frame.t_capture_s - t_capture_s) > _SELECT_MAX_AGE_S:
        return None
    return frame


async def command_loop(handler: CommandHandler, mqtt: Any) -> None:
    """Answer MQTT commands until cancelled: each is applied, then replied to."""
    while True:
        command = await mqtt.next_command(timeout_s=0.5)
        if command is None:
            continue
        accepted, reason = await handler.apply(command, "mqtt")
        if accepted:
            await mqtt.accept(command)
        else:
            await mqtt.reject(command, reason)
        raise_if_cancel_requested()  # a cancel lost in aiomqtt's wait_for
