"""The operator facade of the live app: select, cancel, engage, disengage, hold, set.

Every command (from ``follow.commands.CommandHandler``, the demo's auto-select, the
ground station, the app's own policies, the shutdown) becomes one
``follow.pipeline.operator.OperatorEvent``: recorded, then handed to
``FollowStep.operate``, the same handler the replay gives the recorded events to. What is
live only stays here: the checks on a box against its frame, the tracker's init on the
frame (the tracking thread), and the flight-link calls the step asks for.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from follow.app.link_actions import ActionRunner
from follow.app.tracking import TrackingWorker
from follow.control.controller import FollowController
from follow.core.types import FollowState, Frame
from follow.pipeline.operator import OperatorEvent, OperatorOutcome
from follow.pipeline.step import FollowStep

__all__ = ["OperatorFacade"]

_SELECT_ACCEPT_S = 10.0  # the tracker's init on the selected frame


class OperatorFacade:
    """What an operator may ask of the running app (``follow.commands.OperatorActions``,
    and the demo's ``follow.app.demo_operator.DemoTarget``)."""

    def __init__(
        self,
        step: FollowStep,
        worker: TrackingWorker,
        runner: ActionRunner,
        latest_frame: Callable[[], Frame | None],
        frame_at_ts: Callable[[float], Frame | None],
        record: Callable[..., None],
        on_transitions: Callable[[], None],
        clock: Callable[[], float],
    ) -> None:
        self.step = step
        self.worker = worker
        self.runner = runner
        self.latest_frame = latest_frame
        self.frame_at_ts = frame_at_ts
        self._record = record
        self._on_transitions = on_transitions
        self.clock = clock

    @property
    def state(self) -> FollowState:
        """The follow state."""
        return self.step.state

    def engage_blocker(self) -> str | None:
        """Why engaging would be refused now, or None."""
        return self.step.engage_blocker(self.clock())

    @property
    def controller(self) -> FollowController:
        """The controller whose parameters ``set`` changes (for validation)."""
        return self.step.controller

    def operate(self, action: str, t_s: float | None = None, **fields: Any) -> OperatorOutcome:
        """Record one operator event and apply it to the step."""
        event = OperatorEvent(self.clock() if t_s is None else t_s, action, dict(fields))
        outcome = self.step.operate(event)
        extra = (
            {"accepted": outcome.accepted, "reason": outcome.reason} if action == "engage" else {}
        )
        self._record(action, event.t_s, **event.fields, **extra)
        return outcome

    def record_operator(self, action: str, t_s: float | None = None, **fields: Any) -> None:
        """Record an operator event that changed nothing of the pipeline."""
        self._record(action, self.clock() if t_s is None else t_s, **fields)

    async def _carry_out(self, outcome: OperatorOutcome) -> tuple[bool, str]:
        await self.runner.run(outcome.actions)
        self._on_transitions()
        return outcome.accepted, outcome.reason

    # -- the commands ------------------------------------------------------------------

    def select_box(
        self, box_xywh_px: tuple[float, float, float, float], frame: Frame | None = None
    ) -> tuple[bool, str, Any]:
        """Select a target on ``frame`` (default: the newest); (accepted, reason, future)."""
        frame = frame or self.latest_frame()
        if frame is None:
            return False, "no camera frame yet", None
        x, y, w, h = box_xywh_px
        if not (w >= 4.0 and h >= 4.0):
            return False, f"selected box {w:.0f}x{h:.0f} px is smaller than 4x4 px", None
        if x + w <= 0 or y + h <= 0 or x >= frame.width_px or y >= frame.height_px:
            return False, "selected box lies outside the image", None
        event = OperatorEvent(
            self.clock(), "select", {"frame_index": frame.index, "box_xywh_px": box_xywh_px}
        )
        outcome = self.step.operate(event)
        if not outcome.accepted:  # refused (engaged): nothing changed, nothing recorded
            return False, outcome.reason, None
        future = self.worker.select(frame, box_xywh_px)
        self._record("select", event.t_s, **event.fields)
        self._on_transitions()
        return True, outcome.reason, future

    async def select_and_wait(
        self, box_xywh_px: tuple[float, float, float, float], frame: Frame | None = None
    ) -> tuple[bool, str]:
        """Select, then wait for the tracker to accept the box."""
        ok, reason, future = self.select_box(box_xywh_px, frame)
        if not ok:
            return False, reason
        try:
            await asyncio.wait_for(asyncio.wrap_future(future), _SELECT_ACCEPT_S)
        except Exception as exc:  # the tracker refused the box: back to IDLE
            self.operate("cancel", reason="tracker refused the selection")
            self._on_transitions()
            return False, f"tracker refused the selection: {exc}"
        return True, reason

    def cancel(self) -> OperatorOutcome:
        """Forget the target (the flight-link actions are the caller's to carry out)."""
        self.worker.cancel()
        return self.operate("cancel")

    async def cancel_and_stop(self) -> tuple[bool, str]:
        """Forget the target and carry out the stop (an operator's cancel)."""
        return await self._carry_out(self.cancel())

    async def engage(self) -> tuple[bool, str]:
        """Start following, or say why not."""
        return await self._carry_out(self.operate("engage"))

    async def disengage(self, why: str | None = None, **fields: Any) -> tuple[bool, str]:
        """Stop following (keep tracking); ``why`` is the transition's reason."""
        if why is not None:
            fields["why"] = why
        return await self._carry_out(self.operate("disengage", **fields))

    async def hold(self, reason: str) -> tuple[bool, str]:
        """Stop following and hold the vehicle on the app's own policy (recorded)."""
        return await self._carry_out(self.operate("hold", reason=reason))

    def set_params(self, params: dict[str, Any]) -> tuple[bool, str]:
        """Set controller parameters (already validated by the command handler)."""
        outcome = self.operate("set", params=dict(params))
        return outcome.accepted, outcome.reason
