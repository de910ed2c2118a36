"""The demo's operator: select the sim scenario's target, engage when allowed, then make
the scenario's scripted changes (``operator.changes``: controller parameters set some
seconds after engaging, as an operator's ``set`` would)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from follow.commands.handler import validate_set_params
from follow.control.controller import FollowController
from follow.core.types import FollowState, Frame

__all__ = ["DemoTarget", "auto_select"]

_log = logging.getLogger(__name__)


class DemoTarget(Protocol):
    """What the demo operator uses of the app (``FollowApp`` provides it)."""

    @property
    def state(self) -> FollowState: ...

    def latest_frame(self) -> Frame | None: ...

    def engage_blocker(self) -> str | None: ...

    async def select_and_wait(
        self, box_xywh_px: tuple[float, float, float, float], frame: Frame | None = None
    ) -> tuple[bool, str]: ...

    async def engage(self) -> tuple[bool, str]: ...

    @property
    def controller(self) -> FollowController: ...

    def set_params(self, params: dict[str, Any]) -> tuple[bool, str]: ...


async def auto_select(
    app: DemoTarget,
    truth_for: Callable[[int], Any] | None,
    auto_engage: bool,
    changes: Sequence[Any] = (),
) -> None:
    """Select the target when the sim shows it mostly visible; engage if ``auto_engage``,
    then make ``changes`` (``sim.scenario.OperatorChange``: ``after_engage_s``, ``set``).

    ``truth_for(frame_index)`` is the sim camera's ground truth; without it (not the sim
    camera) the demo waits for a real operator instead.
    """
    if truth_for is None:
        _log.warning("auto-select needs the sim camera; waiting for an operator instead")
        return
    while True:
        frame = app.latest_frame()
        truth = truth_for(frame.index) if frame is not None else None
        box = getattr(truth, "box_xywh_px", None)
        if box is not None and getattr(truth, "visible_fraction", 0.0) > 0.8:
            ok, reason = await app.select_and_wait(box, frame)
            _log.info("auto-select: %s", reason)
            if ok:
                break
        await asyncio.sleep(0.1)
    if not auto_engage:
        return
    while app.state == FollowState.TRACKING:
        if app.engage_blocker() is None:
            ok, reason = await app.engage()
            _log.info("auto-engage: %s", reason)
            if ok:
                break
        await asyncio.sleep(0.1)
    await _scripted(app, changes)


async def _scripted(app: DemoTarget, changes: Sequence[Any]) -> None:
    """Each change at its time after engage; a refused one is logged and skipped."""
    loop = asyncio.get_running_loop()
    engaged_s = loop.time()
    for change in sorted(changes, key=lambda c: c.after_engage_s):
        await asyncio.sleep(max(0.0, engaged_s + change.after_engage_s - loop.time()))
        params = dict(change.set)
        reason = validate_set_params(app.controller, params)
        if reason is not None:
            _log.error("scripted change %s refused: %s", params, reason)
            continue
        _accepted, reason = app.set_params(params)
        _log.info("scripted change at %.0f s after engage: %s", change.after_engage_s, reason)
