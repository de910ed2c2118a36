"""What the operator's displays and the ground station see of the running app.

:class:`AppView` is the read side for the operator page (``follow.operator_ui.PageView``),
the MQTT preview and the status line (``follow.app.publishing.OperatorView``).
:class:`GcsAdapter` turns the ground station's camera protocol (QGroundControl's
click-to-track, ``follow.gcs``), which runs on its own thread, into commands on the app's
loop and the tracking status it shows.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Coroutine
from typing import Any

from follow.app import publishing
from follow.app.frames import FramePump
from follow.commands.handler import CommandHandler, frame_within, validate_set_params
from follow.core.frame_time import monotonic_of
from follow.core.types import FollowState, Frame
from follow.mqtt.commands import CancelCommand, SelectCommand, SelectionKind
from follow.pipeline.step import FollowStep

__all__ = ["AppView", "GcsAdapter"]

_GCS_CALL_TIMEOUT_S = 15.0


class AppView:
    """The app as the operator's displays read it; nothing here changes state."""

    def __init__(
        self,
        step: FollowStep,
        pump: Callable[[], FramePump | None],
        state_dict: Callable[[], dict[str, Any]],
        world_time_s: Callable[[], float],
    ) -> None:
        self.step = step
        self._pump = pump
        self._state_dict = state_dict
        self._world_time_s = world_time_s

    @property
    def state(self) -> FollowState:
        """The follow state."""
        return self.step.state

    def world_time_s(self) -> float:
        """Time in the sim world (for the annotation)."""
        return self._world_time_s()

    def state_dict(self) -> dict[str, Any]:
        """The published state."""
        return self._state_dict()

    def latest_frame(self) -> Frame | None:
        """The newest camera frame (None before the first)."""
        pump = self._pump()
        return pump.latest if pump else None

    def frame_at_ts(self, frame_ts: float) -> Frame | None:
        """The kept frame an operator named by its ``frame_ts`` (None: no longer kept)."""
        pump = self._pump()
        if pump is None:
            return None
        t_capture_s = monotonic_of(frame_ts)
        return frame_within(pump.frame_near(t_capture_s), t_capture_s)

    def frame_size(self) -> tuple[int, int] | None:
        """(width, height) of the newest frame, once there is one."""
        frame = self.latest_frame()
        return None if frame is None else (frame.width_px, frame.height_px)

    def frame_jpeg(self, frame: Frame, width_px: int, jpeg_quality: int) -> bytes | None:
        """``frame`` annotated (box, score, state, command) as a JPEG."""
        return publishing.annotated_jpeg(self, frame, width_px, jpeg_quality)

    def validate_set(self, params: dict[str, Any]) -> str | None:
        """Why ``set`` with ``params`` would be refused, or None (nothing is applied)."""
        return validate_set_params(self.step.controller, params)

    def param_inputs(self) -> list[Any]:
        """The controller parameters an operator page offers, with their bounds."""
        from follow.operator_ui.params import param_inputs

        controller = self.step.controller
        return list(param_inputs(controller.config, controller.safety))


class GcsAdapter:
    """The ground station's select and cancel, as commands of the one command handler."""

    def __init__(
        self,
        commands: CommandHandler,
        view: AppView,
        loop: Callable[[], asyncio.AbstractEventLoop | None],
    ) -> None:
        self._commands = commands
        self._view = view
        self._loop = loop
        self._requests = 0

    def _blocking(
        self, coro_fn: Callable[..., Coroutine[Any, Any, tuple[bool, str]]]
    ) -> Callable[..., tuple[bool, str]]:
        """A blocking call for the ground station's thread that runs ``coro_fn`` on the loop."""

        def call(*args: Any) -> tuple[bool, str]:
            loop = self._loop()
            if loop is None or loop.is_closed():
                return False, "the app is not running"
            future = asyncio.run_coroutine_threadsafe(coro_fn(*args), loop)
            try:
                result: tuple[bool, str] = future.result(timeout=_GCS_CALL_TIMEOUT_S)
            except Exception as exc:  # a timeout or a failure: refused, with the reason
                return False, f"{type(exc).__name__}: {exc}"
            return result

        return call

    @property
    def on_select(self) -> Callable[..., tuple[bool, str]]:
        """Select a normalised box (called from the ground station's thread)."""
        return self._blocking(self._select)

    @property
    def on_cancel(self) -> Callable[..., tuple[bool, str]]:
        """Cancel the target (called from the ground station's thread)."""
        return self._blocking(self._cancel)

    def _request_id(self) -> str:
        self._requests += 1
        return f"gcs-{self._requests}"

    async def _select(self, box_norm: tuple[float, float, float, float]) -> tuple[bool, str]:
        command = SelectCommand(self._request_id(), SelectionKind.BOX, box_norm, True)
        return await self._commands.apply(command, "gcs")

    async def _cancel(self) -> tuple[bool, str]:
        return await self._commands.apply(CancelCommand(self._request_id()), "gcs")

    def status(self) -> Any:
        """What the ground station shows: the tracked box, normalised, while tracking."""
        from follow.gcs.camera import TrackingStatus

        step, frame = self._view.step, self._view.latest_frame()
        track = step.track
        tracking = step.state in (FollowState.TRACKING, FollowState.FOLLOWING)
        if not tracking or track is None or frame is None or track.lost:
            return TrackingStatus(active=False)
        x, y, w, h = track.box_xywh
        fw, fh = frame.width_px, frame.height_px
        return TrackingStatus(active=True, box_norm=(x / fw, y / fh, w / fw, h / fh))
