"""One control tick of the follow pipeline, as a functional core: no clock, no I/O.

``FollowStep.tick`` takes what a tick sees (its time, the telemetry, the newest tracker
result, the newest camera frame's time and size) and runs the stages in their one order:
the speed ratio, the supervisor's telemetry, frame and track checks, the estimate, its
time-driven checks, the search for a lost target, the controller and the safety filter.
It returns the supervisor's actions for the flight link, the command to send, and what
the tick produced. Operator commands go through :meth:`FollowStep.operate`.

The live app (``follow.app``) runs it against MAVSDK, the tracking thread and the
recorder; ``follow replay`` runs the same object against a recording. The flight link's
part is modelled here by the effect of each action (``StartOffboard`` starts sending,
``StopOffboard`` and ``StopSetpoints`` stop it); the app reports a link call that failed
(:meth:`FollowStep.action_failed`) and the step decides what follows.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from follow.config import AppConfig
from follow.control.controller import FollowController
from follow.control.gimbal import GimbalController
from follow.core.geometry import CameraModel, CameraMount
from follow.core.types import (
    FollowState,
    GimbalCommand,
    TargetEstimate,
    Telemetry,
    TrackUpdate,
    VelocityCommand,
)
from follow.estimation.estimator import TargetEstimator
from follow.estimation.gimbal_attitude import GimbalAttitudeHistory, gimbal_mount
from follow.estimation.speed_ratio import SpeedRatioEstimator
from follow.pipeline.operator import OperatorEvent, OperatorOutcome
from follow.pipeline.search import lost_target_pixel
from follow.safety import actions as act
from follow.safety.gimbal_watch import GimbalWatch
from follow.safety.supervisor import SafetySupervisor

__all__ = ["FollowStep", "TickInput", "TickOutput"]

_ENGAGED = (FollowState.FOLLOWING, FollowState.LOST)


@dataclass(frozen=True)
class TickInput:
    """What one control tick sees.

    ``frame_t_capture_s`` and ``frame_size_px`` are the newest camera frame's (None and
    the camera's size before the first frame); ``track`` is the tracker's newest result
    for the current target when it is new this tick; ``can_search`` says whether the
    tracker can be sent to look for a lost target (SiamAPN with a target, and a frame).
    """

    t_s: float
    dt_s: float
    telemetry: Telemetry
    frame_t_capture_s: float | None
    frame_size_px: tuple[int, int]
    track: TrackUpdate | None = None
    can_search: bool = False


@dataclass(frozen=True)
class TickOutput:
    """What one tick decided."""

    t_s: float
    track: TrackUpdate | None
    estimate: TargetEstimate | None  # the estimate computed in this tick, if any
    live_estimate: TargetEstimate | None  # the newest estimate (what the controller saw)
    command: VelocityCommand  # controller output
    safe_command: VelocityCommand  # after the safety filter: the one to send
    state: FollowState  # after the tick
    sending: bool  # whether the command goes to the vehicle
    actions: tuple[act.Action, ...] = ()  # for the flight link, in order
    search_pixel: tuple[float, float] | None = None  # where the tracker is sent to look
    gimbal_command: GimbalCommand | None = None  # the gimbal's rates; None: not pointed

    @property
    def action_names(self) -> tuple[str, ...]:
        """The actions' kinds, for the replay's rows."""
        return tuple(type(a).__name__ for a in self.actions)


class FollowStep:
    """The pipeline's state between ticks: estimator, supervisor, speed ratio, controller,
    the newest telemetry, track, estimate and command, and the link's offboard flags as
    the actions left them.

    The estimator needs the camera model; the app knows it only once the scenario is
    loaded, so it may be given later with :meth:`use_camera`. ``lost_score`` is the
    tracker's low-frame threshold (``follow.tracking.backends.lost_score_of``): a frame
    below it never steers and never confirms a target.
    """

    def __init__(
        self,
        config: AppConfig,
        camera: CameraModel | None = None,
        lost_score: float | None = None,
    ) -> None:
        self.config = config
        self.lost_score = lost_score
        self.supervisor = SafetySupervisor(config.effective_safety(lost_score))
        self.controller = FollowController(config.controller, config.safety)
        self.speed_ratio = SpeedRatioEstimator(initial_ratio=config.controller.speed_ratio_initial)
        self.estimator: TargetEstimator | None = None
        if camera is not None:
            self.use_camera(camera)
        self.estimate: TargetEstimate | None = None
        self.estimate_frame_s: float | None = None  # capture time of the newest estimate
        self.track: TrackUpdate | None = None
        self.sending = False  # the app streams setpoints
        self.offboard_active = False  # the flight link's offboard, as the actions left it
        self.last_frame_s = -math.inf
        self.telemetry = Telemetry()
        self.raw_command = VelocityCommand.zero()
        self.command = VelocityCommand.zero()
        self.set_params: list[tuple[float, str, Any]] = []
        gimbal = config.gimbal
        self.gimbal_history = GimbalAttitudeHistory()
        self.gimbal_controller = GimbalController(gimbal) if gimbal.enabled else None
        self.gimbal_watch = GimbalWatch(gimbal)
        self.gimbal_command = GimbalCommand.zero()  # in force since the last tick
        self.gimbal_yielded = False  # yielded in this engagement: not taken back

    def use_camera(self, camera: CameraModel) -> None:
        """Build the estimator for ``camera`` (before the first tick)."""
        self.estimator = TargetEstimator(camera, self.config.effective_estimator(self.lost_score))

    @property
    def state(self) -> FollowState:
        """The follow state."""
        return self.supervisor.state

    @property
    def estimate_fresh_s(self) -> float:
        """How long an estimate steers the controller (``safety.estimate_timeout_s``)."""
        return self.config.safety.estimate_timeout_s

    # -- the tick ----------------------------------------------------------------------

    def tick(self, tick: TickInput) -> TickOutput:
        """Run one control tick (see the module docstring)."""
        sup, now_s, tel, estimator = self.supervisor, tick.t_s, tick.telemetry, self.estimator
        if estimator is None:
            raise RuntimeError("FollowStep.tick before use_camera: no estimator")
        flying_ours = self.state == FollowState.FOLLOWING and self.sending and self.offboard_active
        self.speed_ratio.observe(tel, self.telemetry, self.command, flying_ours)
        self.controller.set_vehicle_speed_ratio(self.speed_ratio.ratio)
        self.telemetry = tel
        self.gimbal_history.observe(tel)
        actions: list[act.Action] = list(sup.on_telemetry(tel, now_s))
        if tick.frame_t_capture_s is not None and tick.frame_t_capture_s > self.last_frame_s:
            self.last_frame_s = tick.frame_t_capture_s
            sup.on_frame(tick.frame_t_capture_s)
        estimate: TargetEstimate | None = None
        update = tick.track
        if update is not None:
            self.track = update
            actions += sup.on_track(update, now_s)
            mount = self._mount_at(update.t_capture_s)
            estimate = estimator.update(
                update, tick.frame_size_px, tel, update.t_capture_s, mount=mount
            )
            actions += sup.on_estimate(estimate, now_s)
            if estimate is not None:
                self.estimate = estimate
                self.estimate_frame_s = update.t_capture_s
        actions += sup.tick(now_s)
        if self.gimbal_controller is not None:
            actions += self._gimbal_tick(now_s)
        self._apply(actions)
        search_pixel = None
        if tick.can_search:
            search_pixel = lost_target_pixel(
                sup, estimator, now_s, tel, tick.frame_size_px, self._mount_at(now_s)
            )
            if search_pixel is not None:
                sup.search_moved()
                estimator.restart()
        fresh = self.estimate is not None and now_s - self.estimate.t_s <= self.estimate_fresh_s
        raw = self.controller.step(self.estimate if fresh else None, tick.dt_s)
        command = sup.filter(raw, tel, now_s)
        self.raw_command, self.command = raw, command
        gimbal_command = self._gimbal_step(fresh, tick.dt_s)
        return TickOutput(
            t_s=now_s,
            track=update,
            estimate=estimate,
            live_estimate=self.estimate,
            command=raw,
            safe_command=command,
            state=sup.state,
            sending=self.sending and self.offboard_active,
            actions=tuple(actions),
            search_pixel=search_pixel,
            gimbal_command=gimbal_command,
        )

    def engage_blocker(self, now_s: float) -> str | None:
        """Why engage would be refused now (the supervisor's reasons, then the gimbal's),
        or None when it would be accepted."""
        return self.supervisor.engage_blocker(now_s) or self.gimbal_blocker(now_s)

    # -- the gimbal ------------------------------------------------------------------------

    @property
    def gimbal_pointing(self) -> bool:
        """Whether the app holds the gimbal and points it."""
        return self.gimbal_watch.pointing

    def gimbal_blocker(self, now_s: float) -> str | None:
        """Why the gimbal keeps the vehicle from engaging now (``gimbal.enabled`` only)."""
        if self.gimbal_controller is None:
            return None
        return self.gimbal_watch.blocker(self.telemetry, now_s)

    def _mount_at(self, t_s: float) -> CameraMount | None:
        """The camera's mount at ``t_s`` as the gimbal's reports put it (None: the camera's
        own, without ``gimbal.enabled`` or before the first report)."""
        if self.gimbal_controller is None or self.estimator is None:
            return None
        attitude = self.gimbal_history.at(t_s)
        if attitude is None:
            return None
        return gimbal_mount(self.estimator.camera.mount, attitude)

    def _gimbal_tick(self, now_s: float) -> list[act.Action]:
        """The gimbal's watch, then control taken or released as the state asks (before
        the controller and the filter, so that a fault's hold zeroes this tick's command)."""
        watch, sup = self.gimbal_watch, self.supervisor
        actions: list[act.Action] = []
        verdict = watch.judge(
            self.telemetry, self.gimbal_history.latest, self.gimbal_command, now_s
        )
        if verdict is not None and verdict.kind == "yield":
            self.gimbal_yielded = True
            actions += self._release_gimbal(verdict.reason)
            sup.note(now_s, verdict.reason)
        elif verdict is not None:  # a fault: hold, as for a stalled camera
            actions += sup.hold(now_s, verdict.reason).actions
        return actions + self._gimbal_follow_state(now_s)

    def _gimbal_follow_state(self, now_s: float) -> list[act.Action]:
        """Point the gimbal on entering FOLLOWING or LOST, release it on leaving them."""
        if self.gimbal_controller is None:
            return []
        engaged = self.state in _ENGAGED
        if not engaged:
            self.gimbal_yielded = False
            if self.gimbal_watch.pointing:
                return self._release_gimbal(f"not following ({self.state.value})")
            return []
        if self.gimbal_watch.pointing or self.gimbal_yielded:
            return []
        self.gimbal_watch.start(now_s, self.gimbal_history.latest)
        self.gimbal_controller.reset()
        self.gimbal_command = GimbalCommand.zero()
        return [act.PointGimbal(self.state.value.lower())]

    def _release_gimbal(self, reason: str) -> list[act.Action]:
        """Stop pointing the gimbal and hand its control back (after a yield too: the
        manager releases only a control the app still holds)."""
        self.gimbal_watch.stop()
        if self.gimbal_controller is not None:
            self.gimbal_controller.reset()
        self.gimbal_command = GimbalCommand.zero()
        return [act.ReleaseGimbal(reason)]

    def _gimbal_step(self, fresh: bool, dt_s: float) -> GimbalCommand | None:
        """The gimbal's rates this tick while pointing it, else None."""
        controller = self.gimbal_controller
        if controller is None or not self.gimbal_watch.pointing:
            return None
        estimate = self.estimate if fresh and self.state == FollowState.FOLLOWING else None
        command = controller.step(
            estimate,
            self.gimbal_history.latest,
            self.telemetry.yaw_deg,
            self.command.yaw_rate_deg_s,
            dt_s,
        )
        self.gimbal_command = command
        return command

    def estimate_is_fresh(self, now_s: float) -> bool:
        """Whether the newest estimate still steers at ``now_s``."""
        return self.estimate is not None and now_s - self.estimate.t_s <= self.estimate_fresh_s

    # -- the flight link's part ----------------------------------------------------------

    def _apply(self, actions: Iterable[act.Action]) -> None:
        """The effect of each action on what the app sends (the link's flags)."""
        for action in actions:
            if isinstance(action, act.StartOffboard):
                self.controller.reset()
                self.offboard_active = True
                self.sending = True
            elif isinstance(action, (act.StopSetpoints, act.StopOffboard)):
                self._stop_sending()
                self.offboard_active = False

    def _stop_sending(self) -> None:
        self.sending = False
        self.controller.reset()

    def action_failed(self, action: act.Action, t_s: float, detail: str) -> list[act.Action]:
        """The flight link could not carry ``action`` out: what the step does about it
        (a failed offboard start stops sending and holds); the actions that follow."""
        if isinstance(action, act.PointGimbal):
            self._release_gimbal("taking control failed")
            self.gimbal_yielded = True  # not asked again in this engagement
            follow_up = list(self.supervisor.hold(t_s, f"gimbal: {detail}").actions)
            self._apply(follow_up)
            return follow_up + self._gimbal_follow_state(t_s)
        if not isinstance(action, act.StartOffboard):
            return []
        self._stop_sending()
        self.offboard_active = False
        follow_up = list(self.supervisor.on_offboard_failed(t_s, detail))
        self._apply(follow_up)
        return follow_up + self._gimbal_follow_state(t_s)

    def offboard_withdrawn(self) -> None:
        """Offboard came up after the supervisor had stopped (a takeover, a breach while
        it was starting): the app withdrew it."""
        self._stop_sending()
        self.offboard_active = False

    # -- operator commands -------------------------------------------------------------

    def operate(self, event: OperatorEvent) -> OperatorOutcome:
        """Apply one operator event (live or recorded) at its time; see
        :mod:`follow.pipeline.operator` for the events."""
        sup, t_s = self.supervisor, event.t_s
        if event.action == "select":
            decision = sup.select(t_s)
            if decision.accepted:
                if self.estimator is not None:
                    self.estimator.reset()
                self.controller.reset()
                self.estimate = None
            return OperatorOutcome(decision.accepted, decision.reason)
        if event.action == "cancel":
            decision = sup.cancel(t_s)
            self.estimate = None
            return self._outcome(t_s, decision.accepted, decision.reason, decision.actions)
        if event.action == "engage":
            blocker = self.gimbal_blocker(t_s) if sup.state not in _ENGAGED else None
            if blocker is not None:
                return OperatorOutcome(False, blocker)
            decision = sup.engage(t_s)
            return self._outcome(t_s, decision.accepted, decision.reason, decision.actions)
        if event.action == "disengage":
            reason = event.fields.get("why")
            decision = sup.disengage(t_s, str(reason)) if reason else sup.disengage(t_s)
            return self._outcome(t_s, decision.accepted, decision.reason, decision.actions)
        if event.action == "hold":
            decision = sup.hold(t_s, str(event.fields.get("reason", "recorded hold")))
            return self._outcome(t_s, decision.accepted, decision.reason, decision.actions)
        if event.action == "watchdog_trip":
            self.sending = False
            self.offboard_active = False
            trip = list(sup.on_watchdog_trip(t_s))
            self.controller.reset()
            trip += self._gimbal_follow_state(t_s)
            return OperatorOutcome(True, "watchdog trip", tuple(trip))
        if event.action == "set":
            params = dict(event.fields.get("params") or {})
            for name, value in params.items():
                self.controller.set_param(str(name), value)
                self.set_params.append((t_s, str(name), value))
            return OperatorOutcome(True, "set " + ", ".join(f"{k}={v}" for k, v in params.items()))
        return OperatorOutcome(False, f"unknown operator action {event.action!r}")

    def _outcome(
        self, t_s: float, accepted: bool, reason: str, actions: Iterable[act.Action]
    ) -> OperatorOutcome:
        listed = list(actions)
        self._apply(listed)
        listed += self._gimbal_follow_state(t_s)
        return OperatorOutcome(accepted, reason, tuple(listed))
