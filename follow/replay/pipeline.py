"""The app's per-tick pipeline, without I/O: estimator, supervisor, controller, safety.

``ReplayPipeline.tick`` calls the stages in exactly the order of
``follow.app.runtime.FollowApp._tick``; the operator methods mirror ``select_box``,
``cancel``, ``engage``, ``disengage`` and the watchdog trip. Times are passed in (the
recorded ones), never read from a clock, so a replay is a pure function of its inputs.
Flight-link calls are modelled by their effect on the app: ``StartOffboard`` starts
sending, ``StopOffboard``/``StopSetpoints`` stop it; nothing is sent anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from follow.config import AppConfig, SiamAPNTrackerConfig
from follow.control.controller import FollowController
from follow.core.geometry import CameraModel
from follow.core.types import FollowState, TargetEstimate, Telemetry, TrackUpdate, VelocityCommand
from follow.estimation.estimator import TargetEstimator
from follow.estimation.speed_ratio import SpeedRatioEstimator
from follow.pipeline.search import lost_target_pixel
from follow.safety import actions as act
from follow.safety.supervisor import SafetySupervisor

__all__ = ["ReplayPipeline", "TickOutput"]


@dataclass(frozen=True)
class TickOutput:
    """What one replayed tick produced."""

    t_s: float
    track: TrackUpdate | None
    estimate: TargetEstimate | None  # the estimate computed in this tick, if any
    live_estimate: TargetEstimate | None  # the newest estimate (what the controller saw)
    command: VelocityCommand  # controller output
    safe_command: VelocityCommand  # after the safety filter
    state: FollowState  # after the tick
    sending: bool
    actions: tuple[str, ...] = field(default=())


class ReplayPipeline:
    """One follow pipeline driven by recorded (or re-computed) inputs."""

    def __init__(self, config: AppConfig, camera: CameraModel) -> None:
        self.config = config
        self.supervisor = SafetySupervisor(config.effective_safety())
        self.controller = FollowController(config.controller, config.safety)
        self.speed_ratio = SpeedRatioEstimator(initial_ratio=config.controller.speed_ratio_initial)
        self.estimator = TargetEstimator(camera, config.effective_estimator())
        self.estimate: TargetEstimate | None = None
        self.track: TrackUpdate | None = None
        self.sending = False
        self.offboard_active = False  # the flight link's flag
        self.last_frame_s = -math.inf
        self.raw_command = VelocityCommand.zero()
        self.command = VelocityCommand.zero()
        self.set_params: list[tuple[float, str, Any]] = []
        self.telemetry = Telemetry()
        # Whether the tracker can be sent to search for a lost target (the live app's
        # SiamAPN tracker can); the pixel it is sent to in the newest tick, if any.
        self.can_recentre = isinstance(config.tracker, SiamAPNTrackerConfig)
        self.search_pixel: tuple[float, float] | None = None

    @property
    def state(self) -> FollowState:
        """The follow state."""
        return self.supervisor.state

    # -- the tick ----------------------------------------------------------------------

    def tick(
        self,
        now_s: float,
        dt_s: float,
        telemetry: Telemetry,
        frame_t_capture_s: float | None,
        frame_size_px: tuple[int, int],
        update: TrackUpdate | None,
    ) -> TickOutput:
        """One control tick at ``now_s`` (``FollowApp._tick`` without the I/O)."""
        sup = self.supervisor
        flying_ours = self.state == FollowState.FOLLOWING and self.sending
        flying_ours = flying_ours and self.offboard_active
        self.speed_ratio.observe(telemetry, self.telemetry, self.command, flying_ours)
        self.controller.set_vehicle_speed_ratio(self.speed_ratio.ratio)
        self.telemetry = telemetry
        actions: list[act.Action] = list(sup.on_telemetry(telemetry, now_s))
        if frame_t_capture_s is not None and frame_t_capture_s > self.last_frame_s:
            self.last_frame_s = frame_t_capture_s
            sup.on_frame(frame_t_capture_s)
        estimate: TargetEstimate | None = None
        if update is not None:
            self.track = update
            actions += sup.on_track(update, now_s)
            estimate = self.estimator.update(update, frame_size_px, telemetry, update.t_capture_s)
            actions += sup.on_estimate(estimate, now_s)
            if estimate is not None:
                self.estimate = estimate
        actions += sup.tick(now_s)
        self._execute(actions)
        self.search_pixel = None
        if self.can_recentre and frame_t_capture_s is not None:
            pixel = lost_target_pixel(sup, self.estimator, now_s, telemetry, frame_size_px)
            if pixel is not None:
                self.search_pixel = pixel
                sup.search_moved()
                self.estimator.restart()
        fresh = (
            self.estimate is not None
            and now_s - self.estimate.t_s <= self.config.safety.estimate_timeout_s
        )
        raw = self.controller.step(self.estimate if fresh else None, dt_s)
        command = sup.filter(raw, telemetry, now_s)
        self.raw_command, self.command = raw, command
        return TickOutput(
            t_s=now_s,
            track=update,
            estimate=estimate,
            live_estimate=self.estimate,
            command=raw,
            safe_command=command,
            state=sup.state,
            sending=self.sending and self.offboard_active,
            actions=tuple(type(a).__name__ for a in actions),
        )

    def _execute(self, actions: list[act.Action]) -> None:
        for action in actions:
            if isinstance(action, act.StartOffboard):
                self.controller.reset()
                self.offboard_active = True
                self.sending = True
            elif isinstance(action, act.StopSetpoints):
                self._stop_sending()
            elif isinstance(action, act.StopOffboard):
                self._stop_sending()
                self.offboard_active = False

    def _stop_sending(self) -> None:
        self.sending = False
        self.controller.reset()

    # -- operator actions --------------------------------------------------------------

    def select(self, now_s: float) -> bool:
        """``FollowApp.select_box`` once the box passed its checks; True when accepted."""
        decision = self.supervisor.select(now_s)
        if not decision.accepted:
            return False
        self.estimator.reset()
        self.controller.reset()
        self.estimate = None
        return True

    def cancel(self, now_s: float) -> None:
        """``FollowApp.cancel`` and the actions the command handler executes."""
        decision = self.supervisor.cancel(now_s)
        self.estimate = None
        self._execute(list(decision.actions))

    def engage(self, now_s: float) -> bool:
        """``FollowApp.engage``; True when accepted."""
        decision = self.supervisor.engage(now_s)
        self._execute(list(decision.actions))
        return decision.accepted

    def disengage(self, now_s: float) -> None:
        """``FollowApp.disengage``."""
        decision = self.supervisor.disengage(now_s)
        self._execute(list(decision.actions))

    def hold(self, now_s: float, reason: str) -> None:
        """``FollowApp.hold`` (the app's own policy, e.g. a lost broker)."""
        decision = self.supervisor.hold(now_s, reason)
        self._execute(list(decision.actions))

    def watchdog_trip(self, now_s: float) -> None:
        """The dead-man watchdog stopped the vehicle (emergency stop, then HOLD)."""
        self.sending = False
        self.offboard_active = False
        self.supervisor.on_watchdog_trip(now_s)
        self.controller.reset()

    def set_param(self, now_s: float, name: str, value: Any) -> None:
        """A runtime ``set`` command: one controller parameter."""
        self.controller.set_param(name, value)
        self.set_params.append((now_s, name, value))
