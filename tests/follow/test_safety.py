"""The safety supervisor: engage gate, loss, takeover, stalls, link, envelope, dead-man."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from follow.config import SafetyConfig
from follow.core.types import FlightMode, FollowState, TargetEstimate, Telemetry, VelocityCommand
from follow.safety.actions import (
    Hold,
    Land,
    ReturnToLaunch,
    SendZero,
    StartOffboard,
    StopOffboard,
    StopSetpoints,
)
from follow.safety.deadman import DeadManSwitch
from follow.safety.supervisor import SafetySupervisor

DT = 0.05


@dataclass(frozen=True)
class Result:
    box_xywh: tuple[float, float, float, float] = (300.0, 200.0, 20.0, 50.0)
    score: float = 0.9
    lost: bool = False


def _telemetry(**changes: object) -> Telemetry:
    base = Telemetry(
        down_m=-10.0,
        flight_mode=FlightMode.HOLD,
        armed=True,
        in_air=True,
        health_ok=True,
        connected=True,
        battery_remaining_pct=80.0,
    )
    return replace(base, **changes)  # type: ignore[arg-type]


def _estimate(range_m: float = 8.0) -> TargetEstimate:
    return TargetEstimate(
        t_s=0.0,
        box_xywh_px=(300.0, 200.0, 20.0, 50.0),
        score=0.9,
        bearing_deg=0.0,
        elevation_deg=10.0,
        range_m=range_m,
        range_source="ground",
        error_x_norm=0.0,
        error_y_norm=0.0,
    )


class Driver:
    """Feeds the supervisor a 20 Hz world whose parts can be switched off."""

    def __init__(self, config: SafetyConfig | None = None) -> None:
        self.sup = SafetySupervisor(config or SafetyConfig())
        self.t = 0.0
        self.visible = True
        self.camera = True
        self.telemetry_on = True
        self.telemetry = _telemetry()
        self.range_m = 8.0
        # Where the target is (north, east) at a time, and its velocity; None: unknown.
        self.target_at: Callable[[float], tuple[float, float]] | None = None
        self.target_vel = (0.0, 0.0)
        self.actions: list[object] = []
        self.engaged_s = math.nan  # when follow() engaged

    def estimate(self) -> TargetEstimate:
        """The estimate of this tick (a known target's position when there is one)."""
        est = _estimate(self.range_m)
        if self.target_at is None:
            return est
        n, e = self.target_at(self.t)
        return replace(est, t_s=self.t, target_north_m=n, target_east_m=e,
                       target_vel_north_m_s=self.target_vel[0],
                       target_vel_east_m_s=self.target_vel[1])  # fmt: skip

    def step(self, n: int = 1) -> list[object]:
        out: list[object] = []
        for _ in range(n):
            self.t += DT
            if self.telemetry_on:  # fresh data; off, the snapshot freezes and goes stale
                t = self.t
                self.telemetry = replace(self.telemetry, t_s=t, t_position_s=t, t_attitude_s=t)
            # As the app does: the link's cached snapshot every tick, fresh or not.
            out += self.sup.on_telemetry(self.telemetry, self.t)
            if self.camera:
                self.sup.on_frame(self.t)
                result = Result() if self.visible else Result(score=0.0, lost=True)
                out += self.sup.on_track(result, self.t)
                if self.visible:
                    out += self.sup.on_estimate(self.estimate(), self.t)
            out += self.sup.tick(self.t)
        self.actions += out
        return out

    def follow(self) -> None:
        self.sup.select(self.t)
        self.step(self.sup.config.confirm_frames)
        decision = self.sup.engage(self.t)
        assert decision.accepted, decision.reason
        assert decision.actions == (StartOffboard("engage"),)
        self.engaged_s = self.t
        self.telemetry = replace(self.telemetry, flight_mode=FlightMode.OFFBOARD)
        self.step()
        assert self.sup.state == FollowState.FOLLOWING

    def run_until(self, state: FollowState, limit_s: float) -> float:
        start = self.t
        while self.sup.state != state:
            assert self.t - start <= limit_s, f"still {self.sup.state} after {limit_s} s"
            self.step()
        return self.t - start


def _kinds(actions: list[object]) -> list[type]:
    return [type(a) for a in actions]


def test_engage_follows_and_logs_the_transition() -> None:
    d = Driver()
    d.follow()
    log = d.sup.transitions
    assert [(t.from_state, t.to_state) for t in log] == [
        (FollowState.IDLE, FollowState.TRACKING),
        (FollowState.TRACKING, FollowState.FOLLOWING),
    ]
    assert log[1].reason == "engaged by the operator" and log[1].t_s > 0.0
    assert d.sup.commanding


@pytest.mark.parametrize(
    ("setup", "expect"),
    [
        ({"telemetry": {"health_ok": False}}, "not healthy"),
        ({"telemetry": {"armed": False}}, "not armed"),
        ({"telemetry": {"in_air": False}}, "not armed and in the air"),
        ({"telemetry": {"flight_mode": FlightMode.LAND}}, "flight mode LAND"),
        ({"telemetry": {"down_m": -1.0}}, "below"),
        ({"telemetry": {"down_m": -200.0}}, "above"),
        ({"telemetry": {"north_m": 500.0}}, "geofence"),
        ({"telemetry": {"battery_remaining_pct": 5.0}}, "battery"),
        ({"telemetry": {"yaw_deg": math.nan}}, "invalid"),
        ({"telemetry": {"connected": False}}, "not connected"),
        ({"telemetry": {"link_conflict": "two autopilots claim system 1"}}, "second autopilot"),
        ({"range_m": 300.0}, "away"),
        ({"visible": False}, "not confirmed"),
    ],
)
def test_engage_rejections(setup: dict[str, object], expect: str) -> None:
    d = Driver()
    d.telemetry = replace(d.telemetry, **setup.get("telemetry", {}))  # type: ignore[arg-type]
    d.range_m = float(setup.get("range_m", 8.0))  # type: ignore[arg-type]
    d.visible = bool(setup.get("visible", True))
    d.sup.select(d.t)
    d.step(10)
    decision = d.sup.engage(d.t)
    assert not decision.accepted and expect in decision.reason
    assert decision.actions == ()
    assert d.sup.state == FollowState.TRACKING


def test_engage_needs_a_target_and_fresh_telemetry() -> None:
    d = Driver()
    assert d.sup.engage(0.0).reason == "no target selected"
    d.sup.select(d.t)
    d.telemetry_on = False
    d.step(30)  # 1.5 s: the frozen snapshot is older than telemetry_timeout_s
    assert d.sup.engage(d.t).reason == "no current telemetry"


def test_lost_target_zero_at_once_then_hold() -> None:
    config = SafetyConfig(lost_hold_s=2.0)
    d = Driver(config)
    d.follow()
    d.visible = False
    actions = d.step()
    assert d.sup.state == FollowState.LOST and SendZero in _kinds(actions)
    assert d.sup.filter(VelocityCommand(3.0, 1.0, 0.5, 20.0), d.telemetry, d.t).is_zero
    waited = d.run_until(FollowState.HOLD, 3.0)
    assert 2.0 - DT <= waited <= 2.0 + DT
    assert _kinds(d.actions[-3:]) == [SendZero, StopOffboard, Hold]
    assert not d.sup.commanding


def test_regained_before_the_hold() -> None:
    d = Driver()
    d.follow()
    d.visible = False
    d.step(10)
    assert d.sup.state == FollowState.LOST
    d.visible = True
    d.run_until(FollowState.FOLLOWING, 1.0)
    assert d.sup.transitions[-1].reason == "target regained"


def _walker_lost(steps: int, config: SafetyConfig | None = None, range_m: float = 8.0) -> Driver:
    """Follow a target 8 m north of home walking north at 1.5 m/s, then lose it for
    ``steps`` ticks."""
    d = Driver(config)
    d.range_m = range_m
    d.target_vel = (1.5, 0.0)
    d.target_at = lambda t: (8.0 + 1.5 * t, 0.0)
    d.follow()
    d.visible = False
    d.step(steps)
    return d


def test_a_target_seen_elsewhere_after_a_loss_is_not_regained() -> None:
    d = _walker_lost(20)  # 1 s lost: the walker should be 1.5 m further north
    assert d.sup.state == FollowState.LOST
    lost_at = d.t
    d.target_at = lambda t: (8.0 + 1.5 * t, 16.0)  # a lookalike 16 m to the side
    d.visible = True
    d.run_until(FollowState.HOLD, 3.0)
    assert d.t - lost_at == pytest.approx(d.sup.config.lost_hold_s - 1.0, abs=2 * DT)
    states = [tr.to_state for tr in d.sup.transitions]
    assert states[-3:] == [FollowState.LOST, FollowState.LOST, FollowState.HOLD]
    refused = d.sup.transitions[-2].reason
    assert refused.startswith("regain refused: the target seen is 16.0 m from where")
    assert [tr.reason for tr in d.sup.transitions].count(refused) == 1  # recorded once


def test_a_target_seen_where_it_was_heading_is_regained() -> None:
    d = _walker_lost(40)  # 2 s lost
    d.target_at = lambda t: (8.0 + 1.5 * t - 3.0, 4.0)  # it slowed and turned: 5 m off
    d.visible = True
    d.run_until(FollowState.FOLLOWING, 1.0)
    assert d.sup.transitions[-1].reason == "target regained"


def test_the_regain_radius_grows_with_the_range_and_the_loss() -> None:
    # 3 m, or 15 % of the range, + 3 m/s since the reference (the engage, 0.05 s before
    # the loss): 0.5 s lost, then confirm_frames confident frames, judged on the estimate
    # 0.7 s after the reference.
    for range_m, regained in ((8.0, False), (40.0, True)):  # 5.1 m and 8.1 m
        d = _walker_lost(10, SafetyConfig(regain_observe_s=0.0), range_m)
        d.target_at = lambda t: (8.0 + 1.5 * t, 6.5)
        d.visible = True
        d.step(d.sup.config.confirm_frames)
        assert (d.sup.state == FollowState.FOLLOWING) is regained, (range_m, d.sup.state)
    d_refused = _walker_lost(10, SafetyConfig(regain_observe_s=0.0))
    d_refused.target_at = lambda t: (8.0 + 1.5 * t, 6.5)
    d_refused.visible = True
    d_refused.run_until(FollowState.FOLLOWING, 2.0)  # the radius reaches 6.5 m: regained
    refused = [tr.reason for tr in d_refused.sup.transitions if "refused" in tr.reason]
    assert refused == [
        "regain refused: the target seen is 6.5 m from where the lost one was heading "
        "(at most 5.1 m after 0.7 s)"
    ]
    # regained at the first estimate 3.5 m / 3 m/s after the reference (t = 0.3 s)
    assert d_refused.t == pytest.approx(0.3 + 3.5 / 3.0, abs=DT)


@pytest.mark.parametrize(("lookback_s", "regained"), [(0.5, True), (0.0, False)])
def test_a_regain_is_predicted_from_before_the_boxes_went_bad(
    lookback_s: float, regained: bool
) -> None:
    # A 6 m/s target whose box stalls for its last 0.5 s before the loss (an occluded
    # box's centre stops moving, and the estimate's velocity with it).
    d = Driver(SafetyConfig(regain_lookback_s=lookback_s, regain_observe_s=0.0))
    d.range_m = 15.0
    d.target_vel = (6.0, 0.0)
    d.target_at = lambda t: (8.0 + 6.0 * t, 0.0)
    d.follow()
    d.step(20)
    stalled_n = 8.0 + 6.0 * d.t
    d.target_at, d.target_vel = (lambda t: (stalled_n, 0.0)), (0.0, 0.0)
    d.step(10)
    d.visible = False
    d.step(20)
    assert d.sup.state == FollowState.LOST
    d.target_at, d.target_vel = (lambda t: (8.0 + 6.0 * t, 0.0)), (6.0, 0.0)
    d.visible = True
    d.step(d.sup.config.confirm_frames + 1)
    assert (d.sup.state == FollowState.FOLLOWING) is regained


def test_a_regained_target_is_watched_before_it_is_followed() -> None:
    d = _walker_lost(10)
    d.visible = True
    back_at = d.t
    waited = d.run_until(FollowState.FOLLOWING, 2.0)
    # no motion while it is watched: LOST until regain_observe_s of estimates were seen
    assert waited >= d.sup.config.regain_observe_s
    assert waited <= d.sup.config.regain_observe_s + 3 * DT
    assert d.sup.transitions[-1].reason == "target regained"
    assert not any("refused" in tr.reason for tr in d.sup.transitions if tr.t_s >= back_at)


def test_a_lookalike_walking_another_way_is_not_regained() -> None:
    # The walker goes north at 1.5 m/s; where it should be, a lookalike crosses east.
    d = _walker_lost(4)
    lost_at = d.t
    d.target_vel = (0.0, 1.4)
    d.target_at = lambda t: (8.0 + 1.5 * lost_at, 1.4 * (t - lost_at))
    d.visible = True
    d.run_until(FollowState.HOLD, 3.5)
    states = [tr.to_state for tr in d.sup.transitions]
    assert FollowState.FOLLOWING not in states[states.index(FollowState.LOST) :]
    refused = [tr.reason for tr in d.sup.transitions if "refused" in tr.reason]
    assert refused == [
        "regain refused: the target seen moves at (0.0, 1.4) m/s north, east; the lost one "
        "at (1.5, 0.0): 2.1 m/s apart (at most 1.5)"
    ]


def test_a_lost_target_is_searched_for_where_it_is_heading() -> None:
    # The walker is at (8 + 1.5 t, 0): that is where the search goes while nothing is
    # held, or what is held was refused; a candidate being confirmed is left alone.
    d = Driver()
    d.target_vel = (1.5, 0.0)
    d.target_at = lambda t: (8.0 + 1.5 * t, 0.0)
    d.follow()
    assert d.sup.search_point(d.t) is None  # following
    d.visible = False
    d.step(20)
    assert d.sup.state == FollowState.LOST
    assert d.sup.search_point(d.t) == pytest.approx((8.0 + 1.5 * d.t, 0.0))
    d.target_at = lambda t: (8.0 + 1.5 * t, 16.0)  # a lookalike 16 m to the side
    d.visible = True
    d.step(1)
    assert d.sup.search_point(d.t) is None  # a candidate is being confirmed
    d.step(d.sup.config.confirm_frames)
    assert "regain refused" in d.sup.transitions[-1].reason
    assert d.sup.search_point(d.t) == pytest.approx((8.0 + 1.5 * d.t, 0.0))
    d.sup.search_moved()
    assert d.sup.confident_frames == 0
    assert d.sup.search_point(d.t) == pytest.approx((8.0 + 1.5 * d.t, 0.0))
    d.step(1)  # the tracker holds something again: a new candidate, left alone
    assert d.sup.search_point(d.t) is None


def test_no_search_when_regain_search_is_off() -> None:
    d = _walker_lost(20, SafetyConfig(regain_search=False))
    assert d.sup.state == FollowState.LOST
    assert d.sup.search_point(d.t) is None


@pytest.mark.parametrize(("action", "kind"), [("land", Land), ("rtl", ReturnToLaunch)])
def test_lost_action_after_lost_abort(action: str, kind: type) -> None:
    config = SafetyConfig(lost_hold_s=1.0, lost_abort_s=4.0, lost_action=action)  # type: ignore[arg-type]
    d = Driver(config)
    d.follow()
    d.visible = False
    d.run_until(FollowState.HOLD, 1.5)
    d.step(int(2.0 / DT))
    assert kind not in _kinds(d.actions)
    d.step(int(1.5 / DT))
    assert _kinds(d.actions).count(kind) == 1


def test_no_lost_action_when_none() -> None:
    d = Driver(SafetyConfig(lost_hold_s=1.0, lost_abort_s=2.0))
    d.follow()
    d.visible = False
    d.step(int(5.0 / DT))
    assert not {Land, ReturnToLaunch} & set(_kinds(d.actions))


def test_pilot_takeover_stops_setpoints_and_commands_no_mode() -> None:
    d = Driver()
    d.follow()
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.POSCTL)
    actions = d.step()
    assert d.sup.state == FollowState.HOLD
    assert _kinds(actions) == [StopSetpoints]
    assert "pilot" in d.sup.transitions[-1].reason
    assert not d.sup.commanding
    d.step(100)
    assert not {Hold, StopOffboard, StartOffboard} & set(_kinds(d.actions[len(actions) :]))


def test_offboard_never_entered_gives_hold() -> None:
    d = Driver(SafetyConfig(offboard_confirm_s=1.0))
    d.sup.select(d.t)
    d.step(10)
    assert d.sup.engage(d.t).accepted
    d.run_until(FollowState.HOLD, 1.2)
    assert "OFFBOARD" in d.sup.transitions[-1].reason


def test_camera_stall_zero_then_hold() -> None:
    d = Driver(SafetyConfig(camera_stall_s=0.3, camera_stall_hold_s=1.0, lost_hold_s=5.0))
    d.follow()
    d.camera = False
    waited = d.run_until(FollowState.LOST, 0.5)
    assert waited <= 0.3 + 2 * DT
    assert d.sup.transitions[-1].reason == "camera stalled"
    d.run_until(FollowState.HOLD, 1.0)
    assert d.sup.transitions[-1].reason == "camera stalled"


def test_link_lost_then_hold_on_reconnect() -> None:
    d = Driver()
    d.follow()
    d.telemetry = replace(d.telemetry, connected=False)
    actions = d.step()
    assert d.sup.state == FollowState.HOLD
    assert _kinds(actions) == [SendZero, StopSetpoints]
    d.telemetry = replace(d.telemetry, connected=True, flight_mode=FlightMode.OFFBOARD)
    actions = d.step()
    assert _kinds(actions) == [StopOffboard, Hold]
    assert _kinds(d.step(5)) == []


def test_a_second_autopilot_in_flight_is_zero_and_hold_and_stays() -> None:
    d = Driver()
    d.follow()
    conflict = "two autopilots claim system 1 component 1: 127.0.0.1:1000 and 127.0.0.1:2000"
    d.telemetry = replace(d.telemetry, link_conflict=conflict)
    actions = d.step()
    assert d.sup.state == FollowState.HOLD
    assert _kinds(actions) == [SendZero, StopOffboard, Hold]
    assert d.sup.transitions[-1].reason == f"second autopilot on the flight link: {conflict}"
    d.step(10)
    refusal = d.sup.engage(d.t)
    assert not refusal.accepted and conflict in refusal.reason  # it stays refused


@pytest.mark.parametrize("mode", [FlightMode.POSCTL, FlightMode.RETURN_TO_LAUNCH, FlightMode.HOLD])
def test_reconnect_in_a_mode_the_app_did_not_set_commands_nothing(mode: FlightMode) -> None:
    d = Driver()
    d.follow()
    d.telemetry = replace(d.telemetry, connected=False)
    d.step()
    assert d.sup.transitions[-1].reason == "flight link lost"
    # Back, but the pilot, a ground station or a failsafe chose the mode meanwhile.
    d.telemetry = replace(d.telemetry, connected=True, flight_mode=mode)
    assert _kinds(d.step()) == []
    assert "no mode commanded" in d.sup.transitions[-1].reason
    assert not d.sup.may_command_mode


def test_stale_telemetry_with_heartbeats_holds_within_the_timeout() -> None:
    # The link stays connected (heartbeats) but position and attitude stop updating;
    # the app keeps handing the supervisor the cached snapshot every tick.
    d = Driver(SafetyConfig(telemetry_timeout_s=1.0))
    d.follow()
    d.telemetry_on = False
    t_frozen = d.telemetry.data_time_s
    waited = d.run_until(FollowState.HOLD, 2.0)
    assert d.t - t_frozen <= 1.0 + 2 * DT, waited
    assert d.sup.transitions[-1].reason.startswith("telemetry stale")
    assert _kinds(d.actions[-3:]) == [SendZero, StopOffboard, Hold]
    assert d.sup.filter(VelocityCommand(3.0, 0.0, 0.0, 0.0), d.telemetry, d.t).is_zero


def test_a_stale_snapshot_never_gives_motion() -> None:
    # The reviewer's case: a 5.3 s old snapshot, limit 1 s, handed over as current.
    d = Driver(SafetyConfig(telemetry_timeout_s=1.0))
    d.follow()
    stale = replace(d.telemetry, t_s=d.t - 5.3, t_position_s=d.t - 5.3, t_attitude_s=d.t - 5.3)
    d.sup.on_telemetry(stale, d.t)
    assert d.sup.filter(VelocityCommand(3.0, 0.0, 0.0, 0.0), stale, d.t).is_zero
    d.sup.tick(d.t)
    assert d.sup.state == FollowState.HOLD


def test_invalid_telemetry_gives_zero_and_holds_at_once() -> None:
    # A NaN attitude (a failing estimator) arrives on time: fresh, but not usable.
    d = Driver()
    d.follow()
    bad = replace(d.telemetry, invalid="attitude")
    actions = d.sup.on_telemetry(bad, d.t)
    assert d.sup.state == FollowState.HOLD
    assert d.sup.transitions[-1].reason == "telemetry invalid: non-finite attitude"
    assert _kinds(actions) == [SendZero, StopOffboard, Hold]
    assert d.sup.filter(VelocityCommand(3.0, 0.0, 0.0, 0.0), bad, d.t).is_zero
    assert d.sup.engage_blocker(d.t) == "telemetry invalid: non-finite attitude"


def test_pilot_mode_while_held_cancels_lost_action() -> None:
    config = SafetyConfig(lost_hold_s=0.5, regain_observe_s=0.3, lost_action="land",
                          lost_abort_s=1.0)  # fmt: skip
    d = Driver(config)
    d.follow()
    d.visible = False
    d.run_until(FollowState.HOLD, 1.0)
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.HOLD)
    d.step()
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.POSCTL)  # the pilot flies
    d.step(30)
    assert Land not in _kinds(d.actions)
    assert "lost_action land skipped" in d.sup.transitions[-1].reason


@pytest.mark.parametrize(
    ("change", "expect"),
    [
        ({"north_m": 150.0}, "geofence"),
        ({"down_m": -0.5}, "below"),
        ({"down_m": -70.0}, "above"),
        ({"battery_remaining_pct": 3.0}, "battery"),
        ({"north_m": math.nan}, "invalid"),
    ],
)
def test_breach_gives_hold(change: dict[str, object], expect: str) -> None:
    d = Driver()
    d.follow()
    d.telemetry = replace(d.telemetry, **change)  # type: ignore[arg-type]
    actions = d.step()
    assert d.sup.state == FollowState.HOLD and expect in d.sup.transitions[-1].reason
    assert _kinds(actions) == [SendZero, StopOffboard, Hold]


def test_unreported_battery_is_not_judged() -> None:
    d = Driver()
    d.telemetry = replace(d.telemetry, battery_remaining_pct=-1.0)
    d.follow()
    d.step(10)
    assert d.sup.state == FollowState.FOLLOWING


def test_target_too_far_gives_hold() -> None:
    d = Driver()
    d.follow()
    d.range_m = 100.0
    d.step()
    assert d.sup.state == FollowState.HOLD and "away" in d.sup.transitions[-1].reason


def test_only_engage_leaves_hold() -> None:
    d = Driver(SafetyConfig(lost_hold_s=0.5, regain_observe_s=0.3))
    d.follow()
    d.visible = False
    d.run_until(FollowState.HOLD, 1.0)
    d.visible = True
    d.step(40)
    assert d.sup.state == FollowState.HOLD
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.HOLD)
    d.step()
    assert d.sup.engage(d.t).accepted and d.sup.state == FollowState.FOLLOWING


def test_engage_waits_for_the_vehicle_to_report_the_apps_hold() -> None:
    # The app held (it stopped offboard); the mode in its snapshot still reads OFFBOARD
    # (heartbeats come at ~1 Hz). Engaged on that, the HOLD reported a moment later read
    # as a pilot's takeover, and the engage ended at once.
    d = Driver()
    d.follow()
    decision = d.sup.hold(d.t, "MQTT broker lost")
    assert _kinds(list(decision.actions)) == [SendZero, StopOffboard, Hold]
    d.step()
    refused = d.sup.engage(d.t)
    assert not refused.accepted and "not yet reported" in refused.reason, refused.reason
    assert d.sup.state == FollowState.HOLD
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.HOLD)
    d.step()
    assert d.sup.engage(d.t).accepted
    d.step(5)  # HOLD, as reported before OFFBOARD comes up: not a takeover
    assert d.sup.state == FollowState.FOLLOWING
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.OFFBOARD)
    d.step(5)
    assert d.sup.state == FollowState.FOLLOWING


def test_a_refused_hold_blocks_engage_only_while_the_report_may_be_stale() -> None:
    # The vehicle refused the app's Hold and stays in OFFBOARD: after offboard_confirm_s
    # the reading is current, not stale, and engage is judged on it.
    d = Driver(SafetyConfig(offboard_confirm_s=1.0))
    d.follow()
    d.sup.hold(d.t, "MQTT broker lost")
    d.step()
    assert not d.sup.engage(d.t).accepted
    d.step(int(1.2 / DT))
    assert d.sup.engage(d.t).accepted and d.sup.state == FollowState.FOLLOWING


def test_disengage_cancel_and_select_rules() -> None:
    d = Driver()
    d.follow()
    assert not d.sup.select(d.t).accepted
    decision = d.sup.disengage(d.t)
    assert decision.accepted and _kinds(list(decision.actions)) == [SendZero, StopOffboard, Hold]
    assert d.sup.state == FollowState.TRACKING
    assert d.sup.disengage(d.t).reason == "not engaged"
    d.telemetry = replace(d.telemetry, flight_mode=FlightMode.HOLD)
    d.step()
    assert d.sup.engage(d.t).accepted
    decision = d.sup.cancel(d.t)
    assert d.sup.state == FollowState.IDLE and Hold in _kinds(list(decision.actions))


def test_policy_hold_stops_and_names_its_reason() -> None:
    d = Driver()
    d.follow()
    decision = d.sup.hold(d.t, "MQTT broker lost")
    assert decision.accepted and _kinds(list(decision.actions)) == [SendZero, StopOffboard, Hold]
    assert d.sup.state == FollowState.HOLD
    assert d.sup.transitions[-1].reason == "MQTT broker lost"
    again = d.sup.hold(d.t, "MQTT broker lost")
    assert again.reason == "not engaged" and again.actions == ()
    d.step(40)
    assert d.sup.state == FollowState.HOLD  # nothing re-engages by itself


def test_pop_transitions_returns_only_new_ones() -> None:
    d = Driver()
    d.follow()
    assert len(d.sup.pop_transitions()) == 2
    assert d.sup.pop_transitions() == []
    d.sup.disengage(d.t)
    assert [t.to_state for t in d.sup.pop_transitions()] == [FollowState.TRACKING]


def test_watchdog_trip_gives_hold() -> None:
    d = Driver()
    d.follow()
    actions = d.sup.on_watchdog_trip(d.t)
    assert d.sup.state == FollowState.HOLD and SendZero in _kinds(actions)
    assert d.sup.on_watchdog_trip(d.t) == []


def test_dead_man_switch() -> None:
    switch = DeadManSwitch(deadline_s=0.3, period_s=0.05)
    assert not switch.overdue(100.0)  # not armed
    switch.arm(0.0)
    switch.beat(1.0)
    assert not switch.overdue(1.3)
    assert switch.overdue(1.36)
    switch.trip()
    assert not switch.overdue(5.0) and switch.trips == 1
    with pytest.raises(ValueError):
        DeadManSwitch(0.0, 0.05)


def test_filter_geofence_removes_outward_speed() -> None:
    d = Driver(SafetyConfig(geofence_radius_m=100.0, brake_time_s=2.0))
    d.telemetry = replace(d.telemetry, north_m=99.0, yaw_deg=0.0)
    d.follow()
    for _ in range(100):
        d.t += DT
        d.telemetry = replace(d.telemetry, t_s=d.t, t_position_s=d.t, t_attitude_s=d.t)
        d.sup.on_telemetry(d.telemetry, d.t)
        out = d.sup.filter(VelocityCommand(forward_m_s=4.0, right_m_s=1.0), d.telemetry, d.t)
    assert out.forward_m_s == pytest.approx(0.5)  # (100 - 99) / 2 s
    assert out.right_m_s == pytest.approx(1.0)


def test_filter_acceleration_limit() -> None:
    config = SafetyConfig(max_horizontal_accel_m_s2=2.0, max_yaw_accel_deg_s2=100.0)
    d = Driver(config)
    d.follow()
    d.sup.filter(VelocityCommand(), d.telemetry, d.t)
    out = d.sup.filter(
        VelocityCommand(forward_m_s=5.0, yaw_rate_deg_s=50.0), d.telemetry, d.t + 0.1
    )
    assert out.forward_m_s == pytest.approx(0.2)
    assert out.yaw_rate_deg_s == pytest.approx(10.0)


def test_filter_is_zero_unless_following() -> None:
    d = Driver()
    d.sup.select(d.t)
    d.step(10)
    assert d.sup.filter(VelocityCommand(1.0, 1.0, 1.0, 1.0), d.telemetry, d.t).is_zero


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)
speedish = st.one_of(st.floats(-100.0, 100.0), finite_or_not)


@st.composite
def _envelope_step(draw: st.DrawFn) -> dict[str, object]:
    """One control tick: mostly a fresh, finite snapshot inside the envelope and a finite
    command; now and then a NaN, a stale snapshot or a position at or past a limit."""

    def number(lo: float, hi: float) -> float:
        glitch = draw(st.integers(0, 19)) == 0
        return (
            draw(st.sampled_from([math.nan, math.inf, -math.inf]))
            if glitch
            else draw(st.floats(lo, hi))
        )

    bearing = math.radians(draw(st.floats(-180.0, 180.0)))
    distance = draw(st.floats(0.0, 103.0))
    return {
        "command": (*(number(-30.0, 30.0) for _ in range(3)), number(-400.0, 400.0)),
        "dt": draw(st.floats(0.0, 0.25)),
        "north": distance * math.cos(bearing),
        "east": distance * math.sin(bearing),
        "down": -number(1.0, 63.0),
        "yaw": draw(st.floats(-180.0, 180.0)),
        "fresh": draw(st.integers(0, 9)) != 0,
    }


def test_the_first_command_after_engage_ramps_from_the_engage() -> None:
    # The command is zero at engage and may grow at the envelope's rate from then on: the
    # first tick is not lost to a zero, nor does it jump by more than the rate allows.
    config = SafetyConfig()
    d = Driver(config)
    d.follow()
    want = VelocityCommand(forward_m_s=5.0, right_m_s=0.0, down_m_s=0.0, yaw_rate_deg_s=0.0)
    rate = config.max_horizontal_accel_m_s2
    out = d.sup.filter(want, d.telemetry, d.t)
    assert out.forward_m_s == pytest.approx(rate * (d.t - d.engaged_s))
    later = d.sup.filter(want, d.telemetry, d.t + 0.04)
    assert later.forward_m_s == pytest.approx(out.forward_m_s + rate * 0.04)


def test_a_stalled_loop_earns_no_larger_step() -> None:
    # However long since the last command (a blocked loop, a late first tick after
    # engage), one command changes by at most the rate times 0.1 s.
    config = SafetyConfig()
    d = Driver(config)
    d.follow()
    want = VelocityCommand(forward_m_s=5.0, right_m_s=0.0, down_m_s=1.0, yaw_rate_deg_s=60.0)
    late = d.t + 1.5
    tel = replace(d.telemetry, t_s=late, t_position_s=late, t_attitude_s=late)
    d.sup.on_telemetry(tel, late)
    out = d.sup.filter(want, tel, late)
    assert d.sup.state == FollowState.FOLLOWING
    assert out.forward_m_s == pytest.approx(config.max_horizontal_accel_m_s2 * 0.1)
    assert out.down_m_s == pytest.approx(config.max_vertical_accel_m_s2 * 0.1)
    assert out.yaw_rate_deg_s == pytest.approx(config.max_yaw_accel_deg_s2 * 0.1)


def _accel_ok(now: float, before: float, limit: float) -> bool:
    """Within the acceleration limit, or a slow-down (a hard limit may stop at once)."""
    return abs(now - before) <= limit + 1e-9 or (
        abs(now) <= abs(before) + 1e-9 and now * before >= 0
    )


@settings(max_examples=200, deadline=None)
@given(steps=st.lists(_envelope_step(), min_size=5, max_size=30))
def test_filter_never_exceeds_the_limits(steps: list[dict[str, object]]) -> None:
    config = SafetyConfig()
    d = Driver(config)
    d.follow()
    t, previous = d.t, VelocityCommand.zero()
    # The supervisor's dt runs from engage (the command is zero then), then from its
    # previous filter call.
    t_filtered = d.engaged_s
    for step in steps:
        t += float(step["dt"])  # type: ignore[arg-type]
        dt, t_filtered = min(t - t_filtered, 0.1), t  # a longer gap counts as 0.1 s
        north, east, down, yaw = (float(step[k]) for k in ("north", "east", "down", "yaw"))  # type: ignore[arg-type]
        age = 0.0 if step["fresh"] else config.telemetry_timeout_s + 0.5
        tel = replace(d.telemetry, north_m=north, east_m=east, down_m=down, yaw_deg=yaw,
                      t_s=t - age, t_position_s=t - age, t_attitude_s=t - age)  # fmt: skip
        d.sup.on_telemetry(tel, t)
        following = d.sup.state == FollowState.FOLLOWING
        command = VelocityCommand(*step["command"])  # type: ignore[misc]
        out = d.sup.filter(command, tel, t)
        assert out.is_finite
        assert out.horizontal_speed_m_s <= config.max_horizontal_speed_m_s + 1e-9
        assert abs(out.down_m_s) <= config.max_vertical_speed_m_s + 1e-9
        assert abs(out.yaw_rate_deg_s) <= config.max_yaw_rate_deg_s + 1e-9
        usable = following and step["fresh"] and command.is_finite and math.isfinite(down)
        if not usable:
            assert out.is_zero
            previous = out
            continue
        # Acceleration: each axis moves toward the request by at most limit * dt. Near the
        # geofence its second pass may also remove outward speed (a stop a limit demands,
        # never delayed), which turns the vector: there the fence checks below judge it.
        h_limit = config.max_horizontal_accel_m_s2 * dt
        step_h = math.hypot(
            out.forward_m_s - previous.forward_m_s, out.right_m_s - previous.right_m_s
        )
        fence_zone_m = config.max_horizontal_speed_m_s * config.brake_time_s
        near_fence = math.hypot(north, east) >= config.geofence_radius_m - fence_zone_m
        assert (
            near_fence
            or step_h <= h_limit + 1e-9
            or out.horizontal_speed_m_s <= previous.horizontal_speed_m_s + 1e-9
        )
        assert _accel_ok(out.down_m_s, previous.down_m_s, config.max_vertical_accel_m_s2 * dt)
        assert _accel_ok(
            out.yaw_rate_deg_s, previous.yaw_rate_deg_s, config.max_yaw_accel_deg_s2 * dt
        )
        height = -down
        if height <= config.min_height_m:
            assert out.down_m_s <= 0.0
        if height >= config.max_height_m:
            assert out.down_m_s >= 0.0
        distance = math.hypot(north, east)
        if distance >= config.geofence_radius_m:
            c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
            vn = out.forward_m_s * c - out.right_m_s * s
            ve = out.forward_m_s * s + out.right_m_s * c
            assert (vn * north + ve * east) / distance <= 1e-6
        inside = config.min_height_m + 1 < height < config.max_height_m - 1 and distance < 95.0
        parts = (command.forward_m_s, command.right_m_s, command.down_m_s, command.yaw_rate_deg_s)
        wants_motion = max(abs(v) for v in parts) > 0.01
        # A command that reverses an axis ramps through zero, and may land on it exactly.
        before = (previous.forward_m_s, previous.right_m_s, previous.down_m_s,
                  previous.yaw_rate_deg_s)  # fmt: skip
        reversing = any(b * c < 0.0 for b, c in zip(before, parts, strict=True))
        if inside and wants_motion and dt > 0.0 and not reversing:
            assert not out.is_zero, (command, previous, dt)  # a real motion command, judged
        previous = out


event = st.one_of(
    st.tuples(st.just("telemetry"), speedish, speedish, speedish, st.sampled_from(FlightMode)),
    st.tuples(st.just("track"), st.booleans(), finite_or_not),
    st.tuples(st.just("estimate"), finite_or_not),
    st.tuples(st.sampled_from(["select", "engage", "disengage", "cancel", "frame", "tick"])),
    st.tuples(st.just("command"), speedish, speedish, speedish, speedish),
)


@settings(max_examples=200, deadline=None)
@given(events=st.lists(event, max_size=60))
def test_random_event_sequences_stay_safe(events: list[tuple[object, ...]]) -> None:
    config = SafetyConfig(confirm_frames=1)
    sup = SafetySupervisor(config)
    tel = _telemetry(flight_mode=FlightMode.OFFBOARD)
    t = 0.0
    for ev in events:
        t += DT
        kind = ev[0]
        if kind == "telemetry":
            n, e, dn, mode = ev[1:]
            tel = replace(tel, north_m=n, east_m=e, down_m=dn, flight_mode=mode)  # type: ignore[arg-type]
            sup.on_telemetry(tel, t)
        elif kind == "track":
            sup.on_track(Result(score=ev[2], lost=ev[1]), t)  # type: ignore[arg-type]
        elif kind == "estimate":
            sup.on_estimate(_estimate(ev[1]), t)  # type: ignore[arg-type]
        elif kind == "frame":
            sup.on_frame(t)
        elif kind == "tick":
            sup.tick(t)
        elif kind == "command":
            out = sup.filter(VelocityCommand(*ev[1:]), tel, t)  # type: ignore[arg-type]
            assert out.is_finite
            assert out.horizontal_speed_m_s <= config.max_horizontal_speed_m_s + 1e-9
            assert abs(out.down_m_s) <= config.max_vertical_speed_m_s + 1e-9
            assert abs(out.yaw_rate_deg_s) <= config.max_yaw_rate_deg_s + 1e-9
            if sup.state != FollowState.FOLLOWING:
                assert out.is_zero
        else:
            getattr(sup, str(kind))(t)
        assert sup.state in FollowState
        assert sup.commanding == (sup.state in (FollowState.FOLLOWING, FollowState.LOST))
