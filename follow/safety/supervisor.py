"""The safety supervisor: THE owner of the follow state machine and of the envelope.

Pure and synchronous; every method takes the time (``now_s``, one monotonic clock) and
returns what the app must do (``follow.safety.actions``). States (docs/control.md):

- IDLE: no target. ``select`` -> TRACKING.
- TRACKING: the tracker runs; no motion commands. ``engage`` -> FOLLOWING when the target
  is confirmed, the vehicle healthy, its mode allowed and the envelope satisfied.
- FOLLOWING: offboard, commands flow through ``filter``.
- LOST: the target (or the camera) is gone: zero velocity at once, offboard kept so the
  vehicle hovers; regained after ``confirm_frames`` confident frames; HOLD after
  ``lost_hold_s`` (camera: ``camera_stall_hold_s``).
- HOLD: we stopped commanding (offboard left, autopilot Hold) or the pilot took over;
  only an operator's ``engage`` leaves it (``select``/``cancel`` change the target).

Never fight the pilot (``follow.safety.mode_authority``): once the vehicle is in a mode the app
did not set, we stop streaming and command no mode again until the operator engages anew.
Telemetry is judged by the time of its position and attitude (``Telemetry.data_time_s``),
not by when the snapshot was handed over: a frozen position stream while heartbeats go on
is stale telemetry, and HOLD follows.
"""

from __future__ import annotations

import logging
import math
from collections import deque

from follow.config.safety import SafetyConfig
from follow.core.types import FlightMode, FollowState, TargetEstimate, Telemetry, VelocityCommand
from follow.estimation.estimator import TrackResultLike
from follow.safety.actions import (
    Action,
    Decision,
    Hold,
    Land,
    ReturnToLaunch,
    SendZero,
    StartOffboard,
    StopOffboard,
    StopSetpoints,
    Transition,
)
from follow.safety.envelope import clip_to_envelope, telemetry_is_finite
from follow.safety.mode_authority import ModeAuthority, ModeCommand

__all__ = ["SafetySupervisor"]

log = logging.getLogger(__name__)

_ENGAGED = (FollowState.FOLLOWING, FollowState.LOST)
_ESTIMATE_HISTORY = 90  # estimates kept while following (3 s at 30 Hz): regain references
# The longest time one command's change is allowed for (s): a loop that stalled longer
# (twice the slowest setpoint period) does not earn a larger step when it comes back.
_MAX_FILTER_DT_S = 0.1


def _fitted_velocity(estimates: deque[TargetEstimate]) -> tuple[float, float] | None:
    """Least-squares velocity (north, east m/s) of the estimates' positions over time."""
    t = [e.t_s for e in estimates]
    mean_t = sum(t) / len(t)
    spread = sum((x - mean_t) ** 2 for x in t)
    if spread <= 0.0:
        return None
    mean_n = sum(e.target_north_m for e in estimates) / len(t)
    mean_e = sum(e.target_east_m for e in estimates) / len(t)
    vel_n = sum((e.t_s - mean_t) * (e.target_north_m - mean_n) for e in estimates) / spread
    vel_e = sum((e.t_s - mean_t) * (e.target_east_m - mean_e) for e in estimates) / spread
    if not (math.isfinite(vel_n) and math.isfinite(vel_e)):
        return None
    return vel_n, vel_e


def _heading_to(lost: TargetEstimate, t_s: float) -> tuple[float, float]:
    """Where the lost target is by ``t_s`` (north, east m): moved on at its velocity."""
    dt_s = max(t_s - lost.t_s, 0.0)
    return (
        lost.target_north_m + lost.target_vel_north_m_s * dt_s,
        lost.target_east_m + lost.target_vel_east_m_s * dt_s,
    )


class SafetySupervisor:
    """State machine, envelope filter and dead-man interface (see the module docstring)."""

    def __init__(self, config: SafetyConfig | None = None, max_log: int = 1000) -> None:
        self.config = config or SafetyConfig()
        self.state = FollowState.IDLE
        self._log: list[Transition] = []
        self._max_log = max_log
        self._unread = 0
        self._confident = 0
        self._telemetry: Telemetry | None = None
        self._telemetry_s = -math.inf
        self._frame_s = -math.inf
        self._estimate: TargetEstimate | None = None
        self._estimate_s = -math.inf
        self._lost_s = math.nan  # when the current loss began
        self._lost_estimate: TargetEstimate | None = None  # the regain's reference
        self._following_estimates: deque[TargetEstimate] = deque(maxlen=_ESTIMATE_HISTORY)
        self._lost_last_t_s = math.nan  # the time of the last estimate before the loss
        self._regain_refused = False  # a refused regain was recorded for this loss
        # The estimates since the loss, of the current run of confident frames.
        self._candidate: deque[TargetEstimate] = deque(maxlen=_ESTIMATE_HISTORY)
        self._candidate_refused = False  # the current candidate failed a regain check
        self._abort_pending = False
        self._offboard_active = False  # we stream setpoints and own OFFBOARD
        self._offboard_seen = False
        self._offboard_start_s = -math.inf
        self._hold_on_reconnect = False
        self._last_output = VelocityCommand.zero()
        self._last_filter_s = math.nan
        self._modes = ModeAuthority()
        self._mode_seen: FlightMode | None = None  # the mode last fed to _modes
        self._mode_command_s = -math.inf  # when the app last commanded a mode

    # -- queries ------------------------------------------------------------------------

    @property
    def transitions(self) -> tuple[Transition, ...]:
        """Every transition kept (the newest ``max_log``), oldest first."""
        return tuple(self._log)

    def pop_transitions(self) -> list[Transition]:
        """The transitions since the last call (to publish and record them)."""
        new = self._log[len(self._log) - min(self._unread, len(self._log)) :]
        self._unread = 0
        return new

    @property
    def commanding(self) -> bool:
        """True while setpoints must stream (FOLLOWING or LOST): what the dead-man guards."""
        return self._offboard_active

    @property
    def may_command_mode(self) -> bool:
        """Whether the vehicle is in a mode the app set (it may command modes)."""
        return self._modes.may_command

    @property
    def watchdog_deadline_s(self) -> float:
        """How late the control loop may be before the watchdog stops the vehicle."""
        return self.config.watchdog_deadline_s

    @property
    def confident_frames(self) -> int:
        """Consecutive confident tracker results so far."""
        return self._confident

    def search_point(self, now_s: float) -> tuple[float, float] | None:
        """Where the tracker should look for the lost target (north, east in m), or None.

        Only while LOST with ``regain_search`` on, when the tracker holds nothing (no
        confident frame) or holds something the regain refused: the lost target's position
        moved on at its velocity to ``now_s`` from the regain's reference. A candidate
        being confirmed is left alone, so its own motion is what the regain judges.
        """
        lost = self._lost_estimate
        if not self.config.regain_search or self.state != FollowState.LOST:
            return None
        if not self._checkable(lost) or not math.isfinite(now_s):
            return None
        if self._confident > 0 and not self._candidate_refused:
            return None
        assert lost is not None
        if not (
            math.isfinite(lost.target_vel_north_m_s) and math.isfinite(lost.target_vel_east_m_s)
        ):
            return lost.target_north_m, lost.target_east_m
        return _heading_to(lost, now_s)

    def search_moved(self) -> None:
        """The tracker was sent to search at ``search_point``: what it held before is not
        the candidate, so the regain starts on a new run of confident frames."""
        self._confident = 0
        self._candidate.clear()
        self._candidate_refused = False

    def snapshot(self, now_s: float) -> dict[str, object]:
        """Key facts for the published state."""
        last = self._log[-1] if self._log else None
        return {
            "state": self.state.value,
            "reason": last.reason if last else "",
            "since_s": (now_s - last.t_s) if last else None,
            "confident_frames": self._confident,
            "lost_for_s": (now_s - self._lost_s) if math.isfinite(self._lost_s) else None,
            "commanding": self._offboard_active,
        }

    def note(self, now_s: float, reason: str) -> None:
        """Record ``reason`` in the transition log without a change of state (an event
        the operator should see, such as the gimbal yielded to another controller)."""
        self._record(now_s, reason)

    # -- operator commands --------------------------------------------------------------

    def select(self, now_s: float) -> Decision:
        """A new target was selected (the app initialises the tracker)."""
        if self.state in _ENGAGED:
            return Decision(False, "disengage before selecting a new target")
        self._confident = 0
        self._estimate = None
        self._following_estimates.clear()
        self._abort_pending = False
        self._to(FollowState.TRACKING, now_s, "target selected")
        return Decision(True, "target selected")

    def cancel(self, now_s: float) -> Decision:
        """Forget the target; stop following if engaged."""
        actions = self._stop_actions("target cancelled", now_s) if self._offboard_active else []
        self._confident = 0
        self._estimate = None
        self._abort_pending = False
        self._to(FollowState.IDLE, now_s, "target cancelled")
        return Decision(True, "target cancelled", tuple(actions))

    def disengage(self, now_s: float, reason: str = "disengaged by the operator") -> Decision:
        """Stop following; keep tracking."""
        if self.state not in _ENGAGED:
            return Decision(True, "not engaged")
        actions = self._stop_actions("disengaged", now_s)
        self._to(FollowState.TRACKING, now_s, reason)
        return Decision(True, "disengaged", tuple(actions))

    def hold(self, now_s: float, reason: str) -> Decision:
        """Stop following and hold the vehicle for ``reason`` (not an operator's wish: the
        app's own policy, e.g. a lost broker); the operator re-engages."""
        if self.state not in _ENGAGED:
            return Decision(True, "not engaged")
        return Decision(True, reason, tuple(self._hold(now_s, reason)))

    def engage(self, now_s: float) -> Decision:
        """Start following, or say why not."""
        if self.state in _ENGAGED:
            return Decision(True, "already engaged")
        reason = self.engage_blocker(now_s)
        if reason is not None:
            return Decision(False, reason)
        self._offboard_active = True
        self._offboard_seen = False
        self._offboard_start_s = now_s
        assert self._telemetry is not None  # engage_blocker checked it
        self._modes.grant(ModeCommand.OFFBOARD, self._telemetry.flight_mode)
        self._mode_command_s = now_s
        self._abort_pending = False
        self._lost_s = math.nan
        self._following_estimates.clear()
        # The command is zero at engage; from now on it may grow at the envelope's rate.
        self._last_output, self._last_filter_s = VelocityCommand.zero(), now_s
        self._to(FollowState.FOLLOWING, now_s, "engaged by the operator")
        return Decision(True, "engaged", (StartOffboard("engage"),))

    def engage_blocker(self, now_s: float) -> str | None:
        """Why engage would be refused now, or None when it would be accepted."""
        c = self.config
        if self.state == FollowState.IDLE:
            return "no target selected"
        if self._confident < c.confirm_frames:
            return f"target not confirmed ({self._confident}/{c.confirm_frames} confident frames)"
        if not now_s - self._estimate_s <= c.estimate_timeout_s or self._estimate is None:
            return "no current target estimate"
        tel = self._telemetry
        if tel is None or not now_s - self._telemetry_s <= c.telemetry_timeout_s:
            return "no current telemetry"
        if tel.invalid:
            return f"telemetry invalid: non-finite {tel.invalid}"
        if not tel.connected:
            return "flight link not connected"
        if tel.link_conflict:
            return f"second autopilot on the flight link: {tel.link_conflict}"
        if not tel.health_ok:
            return "vehicle not healthy"
        if not (tel.armed and tel.in_air):
            return "vehicle not armed and in the air"
        if tel.flight_mode not in c.engage_modes:
            allowed = ", ".join(m.value for m in c.engage_modes)
            return f"flight mode {tel.flight_mode.value} not in {allowed}"
        # Within offboard_confirm_s of the app's last mode command, a mode read before it
        # shows may predate it (after that, the vehicle refused it: the reading stands).
        pending = self._modes.pending
        recent = now_s - self._mode_command_s <= c.offboard_confirm_s
        if pending is not None and recent:
            return (
                f"the vehicle has not yet reported the app's last mode command "
                f"({pending.value}; it reads {tel.flight_mode.value})"
            )
        return self._envelope_breach(tel, strict=True) or self._target_breach(self._estimate)

    # -- events -------------------------------------------------------------------------

    def on_frame(self, now_s: float) -> None:
        """A camera frame arrived."""
        self._frame_s = now_s

    def on_track(self, result: TrackResultLike | None, now_s: float) -> list[Action]:
        """A tracker result (None: no result); counts confident frames, detects loss."""
        ok = (
            result is not None
            and not result.lost
            and math.isfinite(result.score)
            and result.score >= self.config.confirm_min_score
        )
        self._confident = self._confident + 1 if ok else 0
        if not ok:
            self._candidate.clear()  # a new run of confident frames may be something else
            self._candidate_refused = False
        if self.state == FollowState.FOLLOWING and (result is None or result.lost):
            return self._lose(now_s, "target lost by the tracker")
        if self.state == FollowState.LOST:
            return self._try_regain(now_s)
        return []

    def on_estimate(self, estimate: TargetEstimate | None, now_s: float) -> list[Action]:
        """A target estimate (None: the box was unusable or gated)."""
        if estimate is None or not estimate.valid or not math.isfinite(estimate.range_m):
            return []
        self._estimate, self._estimate_s = estimate, now_s
        if self.state == FollowState.FOLLOWING:
            self._following_estimates.append(estimate)
        elif self.state == FollowState.LOST and estimate.t_s > self._lost_last_t_s:
            self._candidate.append(estimate)
        if self.state in _ENGAGED:
            breach = self._target_breach(estimate)
            if breach is not None:
                return self._hold(now_s, breach)
        if self.state == FollowState.LOST:
            return self._try_regain(now_s)
        return []

    def on_telemetry(self, telemetry: Telemetry, now_s: float) -> list[Action]:
        """A telemetry snapshot: pilot takeover, link state and envelope breaches.

        The snapshot counts as current from its ``data_time_s`` (never later than
        ``now_s``), not from ``now_s``: ``tick`` then tells stale telemetry.
        """
        self._telemetry = telemetry
        data_s = telemetry.data_time_s
        self._telemetry_s = min(data_s, now_s) if math.isfinite(data_s) else -math.inf
        if telemetry.autopilot == "ardupilot":
            self._modes.use_ardupilot()
        # Each mode once, as it changes: a snapshot repeats its mode until the next
        # heartbeat, and a repeat of a reading from before a command is no news of it.
        yielded = False
        if telemetry.flight_mode != self._mode_seen:
            self._mode_seen = telemetry.flight_mode
            yielded = self._modes.observe(telemetry.flight_mode)
        if not telemetry.connected:
            return self._link_lost(now_s)
        if telemetry.link_conflict and self.state in _ENGAGED:  # whose telemetry is this?
            return self._hold(
                now_s, f"second autopilot on the flight link: {telemetry.link_conflict}"
            )
        if telemetry.invalid and self.state in _ENGAGED:
            return self._hold(now_s, f"telemetry invalid: non-finite {telemetry.invalid}")
        mode = telemetry.flight_mode
        if self._hold_on_reconnect:
            self._hold_on_reconnect = False
            if mode == FlightMode.OFFBOARD and self._commanded(ModeCommand.HOLD, now_s):
                self._record(now_s, "flight link back: hold")
                return [StopOffboard("flight link back"), Hold("flight link back")]
            self._record(now_s, f"flight link back, vehicle in {mode.value}: no mode commanded")
            return []
        if self._offboard_active:
            if mode == FlightMode.OFFBOARD:
                self._offboard_seen = True
            if yielded or (self._offboard_seen and mode != FlightMode.OFFBOARD):
                return self._pilot_took_over(telemetry, now_s)
        if self.state in _ENGAGED:
            breach = self._envelope_breach(telemetry, strict=False)
            if breach is not None:
                return self._hold(now_s, breach)
        return []

    def on_watchdog_trip(self, now_s: float) -> list[Action]:
        """The dead-man watchdog stopped the vehicle: record it and hold."""
        if not self._offboard_active:
            return []
        return self._hold(now_s, "control loop missed its deadline")

    def on_offboard_failed(self, now_s: float, detail: str) -> list[Action]:
        """Starting offboard failed after engage: hold, with the failure as the reason."""
        if not self._offboard_active:
            return []
        return self._hold(now_s, f"offboard start failed: {detail}")

    def tick(self, now_s: float) -> list[Action]:
        """Time-driven checks: stalls, timeouts, the lost-target clock and lost_action."""
        c = self.config
        if self.state in _ENGAGED:
            if not now_s - self._telemetry_s <= c.telemetry_timeout_s:
                tel = self._telemetry
                if tel is None or not tel.connected:
                    return self._link_lost(now_s)
                age = now_s - self._telemetry_s
                return self._hold(
                    now_s, f"telemetry stale ({age:.1f} s old > {c.telemetry_timeout_s:g} s)"
                )
            late = now_s - self._offboard_start_s > c.offboard_confirm_s
            if self._offboard_active and not self._offboard_seen and late:
                return self._hold(now_s, "vehicle did not enter OFFBOARD")
        if self.state == FollowState.FOLLOWING:
            if not now_s - self._frame_s <= c.camera_stall_s:
                return self._lose(now_s, "camera stalled")
            if not now_s - self._estimate_s <= c.estimate_timeout_s:
                return self._lose(now_s, "no current target estimate")
        elif self.state == FollowState.LOST:
            if not now_s - self._frame_s <= c.camera_stall_hold_s:
                return self._hold(now_s, "camera stalled")
            if now_s - self._lost_s >= c.lost_hold_s:
                self._abort_pending = c.lost_action != "none"
                return self._hold(now_s, f"target lost for {c.lost_hold_s:g} s")
        elif (
            self.state == FollowState.HOLD
            and self._abort_pending
            and now_s - self._lost_s >= c.lost_abort_s
        ):
            self._abort_pending = False
            reason = f"target lost for {c.lost_abort_s:g} s"
            command = ModeCommand.LAND if c.lost_action == "land" else ModeCommand.RTL
            if not self._commanded(command, now_s):
                mode = self._current_mode().value
                self._record(now_s, f"lost_action {c.lost_action} skipped: vehicle in {mode}")
                return []
            self._record(now_s, f"lost_action {c.lost_action}: {reason}")
            return [Land(reason)] if c.lost_action == "land" else [ReturnToLaunch(reason)]
        return []

    # -- the envelope -------------------------------------------------------------------

    def filter(
        self, command: VelocityCommand, telemetry: Telemetry | None, now_s: float
    ) -> VelocityCommand:
        """The command to send now: within the envelope while FOLLOWING, else zero."""
        telemetry = telemetry if telemetry is not None else self._telemetry
        if (
            self.state != FollowState.FOLLOWING
            or telemetry is None
            or telemetry.invalid
            or not math.isfinite(now_s)
            or not now_s - self._telemetry_s <= self.config.telemetry_timeout_s
        ):
            self._last_output, self._last_filter_s = VelocityCommand.zero(), now_s
            return self._last_output
        dt = now_s - self._last_filter_s if math.isfinite(self._last_filter_s) else 0.0
        dt = min(dt, _MAX_FILTER_DT_S)
        out = clip_to_envelope(command, telemetry, self.config, self._last_output, dt)
        self._last_output, self._last_filter_s = out, now_s
        return out

    # -- internals ----------------------------------------------------------------------

    def _envelope_breach(self, tel: Telemetry, strict: bool) -> str | None:
        c = self.config
        if not telemetry_is_finite(tel):
            return "telemetry position or heading invalid"
        margin = 0.0 if strict else c.height_breach_margin_m
        if tel.height_m < c.min_height_m - margin:
            return f"height {tel.height_m:.1f} m below {c.min_height_m:g} m"
        if tel.height_m > c.max_height_m + margin:
            return f"height {tel.height_m:.1f} m above {c.max_height_m:g} m"
        distance = math.hypot(tel.north_m, tel.east_m)
        if distance > c.geofence_radius_m:
            return f"geofence breached ({distance:.0f} m from home > {c.geofence_radius_m:g} m)"
        battery = tel.battery_remaining_pct  # negative or NaN: not reported, not judged
        if math.isfinite(battery) and 0.0 <= battery < c.min_battery_pct:
            return f"battery {battery:.0f}% below {c.min_battery_pct:g}%"
        return None

    def _target_breach(self, estimate: TargetEstimate | None) -> str | None:
        if estimate is None:
            return "no current target estimate"
        if estimate.range_m > self.config.max_target_distance_m:
            return f"target {estimate.range_m:.0f} m away > {self.config.max_target_distance_m:g} m"
        return None

    def _try_regain(self, now_s: float) -> list[Action]:
        c = self.config
        fresh = now_s - self._estimate_s <= c.estimate_timeout_s
        frames = now_s - self._frame_s <= c.camera_stall_s
        if self._confident >= c.confirm_frames and fresh and frames:
            miss = self._regain_miss(self._estimate) or self._regain_velocity_miss()
            if miss is not None:
                self._candidate_refused = True
                if not self._regain_refused:
                    self._regain_refused = True
                    self._record(now_s, f"regain refused: {miss}")
                return []
            if not self._regain_watched():
                return []
            self._lost_s = math.nan
            self._to(FollowState.FOLLOWING, now_s, "target regained")
        return []

    def _regain_watched(self) -> bool:
        """Whether the candidate was seen for ``regain_observe_s`` since the loss (always,
        when the lost target's position or the check is not known)."""
        c = self.config
        if c.regain_observe_s <= 0.0 or not self._checkable(self._lost_estimate):
            return True
        return self._candidate_watched_long_enough()

    def _candidate_watched_long_enough(self) -> bool:
        """At least three estimates since the loss, spanning ``regain_observe_s``."""
        cand = self._candidate
        return len(cand) >= 3 and cand[-1].t_s - cand[0].t_s >= self.config.regain_observe_s

    def _regain_velocity_miss(self) -> str | None:
        """Why the candidate's velocity (fitted over the estimates since the loss) is not
        the lost target's, or None (also while too little of it was seen)."""
        c = self.config
        lost = self._lost_estimate
        if c.regain_observe_s <= 0.0 or not self._checkable(lost):
            return None
        if not self._candidate_watched_long_enough():
            return None
        assert lost is not None
        fitted = _fitted_velocity(self._candidate)
        if fitted is None:
            return None
        ref_n, ref_e = lost.target_vel_north_m_s, lost.target_vel_east_m_s
        change = math.hypot(fitted[0] - ref_n, fitted[1] - ref_e)
        allowed = max(c.regain_velocity_miss_m_s,
                      c.regain_velocity_miss_frac * math.hypot(ref_n, ref_e))  # fmt: skip
        if change <= allowed:
            return None
        return (
            f"the target seen moves at ({fitted[0]:.1f}, {fitted[1]:.1f}) m/s north, east; "
            f"the lost one at ({ref_n:.1f}, {ref_e:.1f}): {change:.1f} m/s apart (at most "
            f"{allowed:.1f})"
        )

    @staticmethod
    def _checkable(estimate: TargetEstimate | None) -> bool:
        return estimate is not None and all(
            math.isfinite(v)
            for v in (estimate.target_north_m, estimate.target_east_m, estimate.t_s)
        )

    def _regain_reference(self) -> TargetEstimate | None:
        """The estimate a regain is predicted from: the newest one followed at least
        ``regain_lookback_s`` before the last (the oldest kept, when none is)."""
        history = self._following_estimates
        if not history:
            return self._estimate
        cutoff_s = history[-1].t_s - self.config.regain_lookback_s
        older = [e for e in history if e.t_s <= cutoff_s]
        return older[-1] if older else history[0]

    def _regain_miss(self, estimate: TargetEstimate | None) -> str | None:
        """Why ``estimate`` is not the target lost (too far from where it was heading), or
        None. A lost target whose position is unknown is not checked."""
        c = self.config
        lost = self._lost_estimate
        if estimate is None or lost is None or estimate.t_s <= self._lost_last_t_s:
            return None  # no estimate since the loss: nothing new to judge
        if not (self._checkable(lost) and self._checkable(estimate)):
            return None
        dt_s = max(estimate.t_s - lost.t_s, 0.0)
        pred_n, pred_e = _heading_to(lost, estimate.t_s)
        miss_m = math.hypot(estimate.target_north_m - pred_n, estimate.target_east_m - pred_e)
        base_m = max(c.regain_miss_m, c.regain_miss_range_frac * lost.range_m)
        allowed_m = base_m + c.regain_miss_growth_m_s * dt_s
        if miss_m <= allowed_m:
            return None
        return (
            f"the target seen is {miss_m:.1f} m from where the lost one was heading "
            f"(at most {allowed_m:.1f} m after {dt_s:.1f} s)"
        )

    def _lose(self, now_s: float, reason: str) -> list[Action]:
        self._lost_s = now_s
        self._lost_estimate = self._regain_reference()
        last = self._following_estimates[-1] if self._following_estimates else self._estimate
        self._lost_last_t_s = last.t_s if last is not None else math.nan
        self._regain_refused = False
        self._candidate.clear()
        self._candidate_refused = False
        self._confident = 0
        self._to(FollowState.LOST, now_s, reason)
        return [SendZero(reason)]

    def _hold(self, now_s: float, reason: str) -> list[Action]:
        actions = self._stop_actions(reason, now_s) if self._offboard_active else []
        self._to(FollowState.HOLD, now_s, reason)
        return actions

    def _current_mode(self) -> FlightMode:
        return self._telemetry.flight_mode if self._telemetry is not None else FlightMode.UNKNOWN

    def _commanded(self, command: ModeCommand, now_s: float) -> bool:
        """Record a mode command the app is about to send (False: it may not)."""
        if not self._modes.commanded(command, self._current_mode()):
            return False
        self._mode_command_s = now_s
        return True

    def _stop_actions(self, reason: str, now_s: float) -> list[Action]:
        self._offboard_active = False
        if self._commanded(ModeCommand.HOLD, now_s):
            return [SendZero(reason), StopOffboard(reason), Hold(reason)]
        return [SendZero(reason), StopSetpoints(reason)]  # someone else's mode: leave it

    def _pilot_took_over(self, tel: Telemetry, now_s: float) -> list[Action]:
        self._offboard_active = False
        self._abort_pending = False
        reason = f"pilot or failsafe took over (mode {tel.flight_mode.value})"
        self._to(FollowState.HOLD, now_s, reason)
        return [StopSetpoints(reason)]

    def _link_lost(self, now_s: float) -> list[Action]:
        if self.state not in _ENGAGED:
            return []
        self._hold_on_reconnect = self._offboard_active
        self._offboard_active = False
        self._to(FollowState.HOLD, now_s, "flight link lost")
        return [SendZero("flight link lost"), StopSetpoints("flight link lost")]

    def _to(self, state: FollowState, now_s: float, reason: str) -> None:
        previous = self.state
        self.state = state
        if state != FollowState.FOLLOWING:
            self._last_output = VelocityCommand.zero()
        self._append(Transition(now_s, previous, state, reason))
        log.info("%s -> %s: %s", previous.value, state.value, reason)

    def _record(self, now_s: float, reason: str) -> None:
        self._append(Transition(now_s, self.state, self.state, reason))
        log.warning("%s: %s", self.state.value, reason)

    def _append(self, transition: Transition) -> None:
        self._log.append(transition)
        self._unread += 1
        if len(self._log) > self._max_log:
            del self._log[: len(self._log) - self._max_log]
