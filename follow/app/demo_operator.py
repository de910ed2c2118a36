"""The demo's operator: select the sim scenario's target, then engage when allowed."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any, Protocol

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


async def auto_select(
    app: DemoTarget, truth_for: Callable[[int], Any] | None, auto_engage: bool
) -> None:
    """Select the target when the sim shows it mostly visible; engage if ``auto_engage``.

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
                return
        await asyncio.sleep(0.1)
