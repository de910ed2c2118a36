"""The gimbal's pure parts: its attitude over time, its loop, its watch, and the step that
points it (control taken and released with the state, faults that hold, yielding)."""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np
import pytest

from follow.config import ConfigError, GimbalConfig, load_config
from follow.control.gimbal import GimbalController
from follow.core.geometry import CameraModel, CameraMount, Pose
from follow.core.types import (
    GIMBAL_APP_CONTROLS,
    FlightMode,
    FollowState,
    GimbalCommand,
    TargetEstimate,
    Telemetry,
    TrackUpdate,
)
from follow.estimation.estimator import TargetEstimator
from follow.estimation.gimbal_attitude import GimbalAttitude, GimbalAttitudeHistory, gimbal_mount
from follow.pipeline.operator import OperatorEvent
from follow.pipeline.step import FollowStep, TickInput
from follow.safety import actions as act
from follow.safety.gimbal_watch import GimbalWatch

TARGET_NE_M = (15.0, 2.0)
HEIGHT_M = 10.0


# -- the attitude over time --------------------------------------------------------------


def _tel(t_s: float, pitch: float, yaw: float, **extra: object) -> Telemetry:
    return Telemetry(t_gimbal_s=t_s, gimbal_pitch_deg=pitch, gimbal_yaw_deg=yaw, **extra)  # type: ignore[arg-type]


def test_the_attitude_is_interpolated_to_a_frame_time_and_never_extrapolated() -> None:
    history = GimbalAttitudeHistory()
    assert history.at(1.0) is None
    for t, pitch, yaw in ((1.0, -20.0, 170.0), (1.1, -30.0, -170.0), (1.1, -99.0, 0.0)):
        history.observe(_tel(t, pitch, yaw))  # the repeat at 1.1 s is not kept
    mid = history.at(1.05)
    assert mid is not None and mid.pitch_deg == pytest.approx(-25.0)
    assert mid.yaw_deg == pytest.approx(-180.0) or mid.yaw_deg == pytest.approx(
        180.0
    )  # across ±180
    assert history.at(0.5).pitch_deg == -20.0  # type: ignore[union-attr]
    assert history.at(9.0).pitch_deg == -30.0  # type: ignore[union-attr]
    history.observe(_tel(2.0, math.nan, 0.0))  # a report without an attitude is no sample
    assert history.latest is not None and history.latest.t_s == 1.1


def test_old_attitudes_are_dropped() -> None:
    history = GimbalAttitudeHistory(keep_s=1.0)
    for i in range(50):
        history.observe(_tel(0.1 * (i + 1), -float(i), 0.0))
    assert history.at(0.0).pitch_deg == pytest.approx(-39.0)  # type: ignore[union-attr]


def test_a_mount_from_the_attitude_points_the_camera_so() -> None:
    base = CameraMount(pitch_down_deg=30.0, offset_body_m=(0.1, 0.0, 0.05), stabilised=False)
    mount = gimbal_mount(base, GimbalAttitude(0.0, -50.0, 20.0))
    assert mount.pitch_down_deg == 50.0 and mount.yaw_deg == 20.0 and mount.stabilised
    assert mount.offset_body_m == base.offset_body_m
    camera = CameraModel(mount=mount)
    axis = camera.pixel_ray_ned(320.0, 240.0, Pose(0.0, 0.0, -10.0, 0.2, 0.1, 0.0))
    assert math.degrees(math.asin(axis[2])) == pytest.approx(50.0)  # vehicle tilt ignored
    assert math.degrees(math.atan2(axis[1], axis[0])) == pytest.approx(20.0)


# -- the estimator casts each box from its frame's attitude --------------------------------


def _box_of(camera: CameraModel, pose: Pose) -> tuple[float, float, float, float]:
    n, e = TARGET_NE_M
    corners = np.array(
        [[n + dn, e + de, -z] for dn in (-0.3, 0.3) for de in (-0.3, 0.3) for z in (0.0, 1.8)]
    )
    box = camera.box_corners_px(corners, pose)
    assert box is not None
    return box


def _result(box: tuple[float, float, float, float]) -> TrackUpdate:
    return TrackUpdate(1, 0, 0.0, 0.0, box, 0.9, False, 1.0)


def test_the_range_is_right_when_the_gimbal_has_moved_the_camera() -> None:
    pose = Pose(0.0, 0.0, -HEIGHT_M)
    tel = Telemetry(down_m=-HEIGHT_M)
    base = CameraModel()  # fixed at 30 deg down
    seen_from = dataclasses.replace(base, mount=gimbal_mount(base.mount, GimbalAttitude(0, -55, 8)))
    box = _box_of(seen_from, pose)
    right = TargetEstimator(base).update(_result(box), (640, 480), tel, 1.0, mount=seen_from.mount)
    wrong = TargetEstimator(base).update(_result(box), (640, 480), tel, 1.0)
    truth_m = math.hypot(*TARGET_NE_M)
    assert right is not None and right.range_m == pytest.approx(truth_m, abs=0.6)
    assert right.bearing_body_deg == pytest.approx(math.degrees(math.atan2(2.0, 15.0)), abs=0.5)
    # the line of sight of the box centre: about 0.9 m up the target, 10 m below the camera
    assert right.los_pitch_deg == pytest.approx(-math.degrees(math.atan2(9.1, truth_m)), abs=1.5)
    assert wrong is None or abs(wrong.range_m - truth_m) > 3.0


# -- the loop -----------------------------------------------------------------------------


def _estimate(los_pitch: float, bearing_body: float, vehicle_yaw: float = 0.0) -> TargetEstimate:
    return TargetEstimate(
        t_s=1.0, box_xywh_px=(300, 200, 20, 40), score=0.9, bearing_deg=0.0,
        elevation_deg=0.0, range_m=12.0, range_source="centre", error_x_norm=0.0,
        error_y_norm=0.0, bearing_body_deg=bearing_body, vehicle_yaw_deg=vehicle_yaw,
        los_pitch_deg=los_pitch,
    )  # fmt: skip


def test_the_pitch_loop_drives_toward_the_line_of_sight_within_its_limits() -> None:
    config = GimbalConfig(enabled=True)
    loop = GimbalController(config)
    down = loop.step(_estimate(-40.0, 0.0), GimbalAttitude(0, -30.0, 0.0), 0.0, 0.0, 0.1)
    assert down.pitch_rate_deg_s < 0.0 and down.yaw_rate_deg_s == 0.0
    loop.reset()
    up = loop.step(_estimate(-20.0, 0.0), GimbalAttitude(0, -30.0, 0.0), 0.0, 0.0, 0.1)
    assert up.pitch_rate_deg_s > 0.0
    # the slew limit: 400 deg/s^2 over 0.1 s
    assert abs(up.pitch_rate_deg_s) <= 40.0 + 1e-9
    loop.reset()
    at_stop = loop.step(_estimate(-95.0, 0.0), GimbalAttitude(0, -90.0, 0.0), 0.0, 0.0, 0.1)
    assert at_stop.pitch_rate_deg_s == 0.0  # never into the end of its travel
    for _ in range(100):  # the rate limit, once the slew has built up
        fast = loop.step(_estimate(-80.0, 0.0), GimbalAttitude(0, 0.0, 0.0), 0.0, 0.0, 0.1)
    assert fast.pitch_rate_deg_s == pytest.approx(-config.pitch.max_rate_deg_s)


def test_yaw_points_at_the_target_in_pitch_yaw_mode_and_home_in_pitch_mode() -> None:
    both = GimbalController(GimbalConfig(enabled=True, mode="pitch_yaw", yaw_feedforward=False))
    # The target 20 deg right of the heading it was seen with; the vehicle has since turned
    # 5 deg right and the gimbal is at +10: 5 deg more to go, to the right.
    cmd = both.step(_estimate(-30.0, 20.0, 0.0), GimbalAttitude(0, -30.0, 10.0), 5.0, 0.0, 0.1)
    assert cmd.yaw_rate_deg_s > 0.0
    pitch_only = GimbalController(GimbalConfig(enabled=True, mode="pitch"))
    home = pitch_only.step(_estimate(-30.0, 20.0), GimbalAttitude(0, -30.0, 10.0), 0.0, 0.0, 0.1)
    assert home.yaw_rate_deg_s < 0.0  # back toward the heading
    feed = GimbalController(GimbalConfig(enabled=True, mode="pitch_yaw"))
    turning = feed.step(_estimate(-30.0, 0.0), GimbalAttitude(0, -30.0, 0.0), 0.0, 25.0, 0.1)
    assert turning.yaw_rate_deg_s < 0.0  # against the vehicle's turn


def test_no_estimate_or_attitude_holds_the_gimbal() -> None:
    loop = GimbalController(GimbalConfig(enabled=True))
    assert loop.step(None, GimbalAttitude(0, -30, 0), 0.0, 0.0, 0.1) == GimbalCommand.zero()
    assert loop.step(_estimate(-50, 0), None, 0.0, 0.0, 0.1) == GimbalCommand.zero()
    assert (
        loop.step(_estimate(math.nan, 0), GimbalAttitude(0, -30, 0), 0, 0, 0.1).pitch_rate_deg_s
        == 0.0
    )


# -- the watch ----------------------------------------------------------------------------


def test_the_watch_refuses_a_missing_stale_or_taken_gimbal() -> None:
    watch = GimbalWatch(GimbalConfig(enabled=True))
    assert "no gimbal attitude" in (watch.blocker(Telemetry(), 5.0) or "")
    assert "stale" in (watch.blocker(_tel(4.0, -30, 0), 5.0) or "")
    taken = _tel(4.9, -30, 0, gimbal_controller="system 255 component 190")
    assert "system 255 component 190" in (watch.blocker(taken, 5.0) or "")
    assert watch.blocker(_tel(4.9, -30, 0), 5.0) is None


def test_the_watch_faults_a_silent_gimbal_and_one_that_does_not_follow() -> None:
    config = GimbalConfig(enabled=True)
    watch = GimbalWatch(config)
    watch.start(0.0, GimbalAttitude(0.0, -30.0, 0.0))
    ours = {"gimbal_controller": GIMBAL_APP_CONTROLS}
    assert watch.judge(_tel(0.4, -30, 0, **ours), None, GimbalCommand.zero(), 0.45) is None
    silent = watch.judge(_tel(0.4, -30, 0, **ours), None, GimbalCommand.zero(), 0.95)
    assert silent is not None and silent.kind == "fault" and "stopped reporting" in silent.reason
    # Commanded 30 deg/s down while it stays at -30: far after 0.5 s, a fault 1 s later.
    watch.start(0.0, GimbalAttitude(0.0, -30.0, 0.0))
    verdicts = []
    for i in range(1, 60):
        t = i / 30.0
        latest = GimbalAttitude(t, -30.0, 0.0)
        verdicts.append(watch.judge(_tel(t, -30, 0, **ours), latest, GimbalCommand(-30.0, 0.0), t))
    faults = [i for i, v in enumerate(verdicts) if v is not None]
    assert faults and verdicts[faults[0]].kind == "fault"  # type: ignore[union-attr]
    first_s = (faults[0] + 1) / 30.0
    assert 1.4 <= first_s <= 1.8, first_s  # 15 deg off after 0.5 s, then 1 s


def test_the_watch_yields_to_another_controller_and_faults_an_unconfirmed_take() -> None:
    watch = GimbalWatch(GimbalConfig(enabled=True))
    watch.start(0.0, GimbalAttitude(0.0, -30.0, 0.0))
    gcs = _tel(0.1, -30, 0, gimbal_controller="system 255 component 190")
    verdict = watch.judge(gcs, None, GimbalCommand.zero(), 0.1)
    assert verdict is not None and verdict.kind == "yield" and "255" in verdict.reason
    watch.start(0.0, GimbalAttitude(0.0, -30.0, 0.0))
    assert watch.judge(_tel(1.9, -30, 0), None, GimbalCommand.zero(), 1.9) is None
    late = watch.judge(_tel(2.1, -30, 0), None, GimbalCommand.zero(), 2.1)
    assert late is not None and late.kind == "fault" and "did not report" in late.reason
    watch.start(0.0, GimbalAttitude(0.0, -30.0, 0.0))
    watch.judge(
        _tel(0.1, -30, 0, gimbal_controller=GIMBAL_APP_CONTROLS), None, GimbalCommand(), 0.1
    )
    dropped = watch.judge(_tel(0.2, -30, 0), None, GimbalCommand.zero(), 0.2)
    assert dropped is not None and dropped.kind == "yield"


def test_a_gimbal_with_a_centring_vertical_loop_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="vertical_mode"):
        load_config(None, ["gimbal.enabled=true", "controller.vertical_mode=centre"])
    with pytest.raises(ConfigError, match="min_pitch_deg"):
        load_config(None, ["gimbal.min_pitch_deg=-10", "gimbal.max_pitch_deg=-20"])


# -- the step -----------------------------------------------------------------------------


class _Flight:
    """The step against a scripted world: a hovering vehicle, a target standing still, a
    gimbal that turns at the commanded rate (it stops when ``reporting`` is off)."""

    def __init__(self, *overrides: str) -> None:
        config = load_config(None, [
            "camera.from_scenario=false", "gimbal.enabled=true", "tracker.type=oracle",
            "safety.confirm_frames=3", *overrides,
        ])  # fmt: skip
        self.step = FollowStep(config, config.camera.model())
        self.camera = config.camera.model()
        self.t = 0.0
        self.pitch, self.yaw = -20.0, 0.0
        self.t_report = 0.0
        self.reporting = True
        self.controller = ""
        self.follows_commands = True
        self.mode: FlightMode | None = None  # the pilot's, when set
        self.outputs: list = []

    def telemetry(self) -> Telemetry:
        if self.reporting:
            self.t_report = self.t
        mode = self.mode or (FlightMode.OFFBOARD if self.step.sending else FlightMode.HOLD)
        return Telemetry(
            t_s=self.t, down_m=-HEIGHT_M, flight_mode=mode, armed=True, in_air=True,
            health_ok=True, connected=True,
            t_position_s=self.t, t_attitude_s=self.t, gimbal_pitch_deg=self.pitch,
            gimbal_yaw_deg=self.yaw, t_gimbal_s=self.t_report, gimbal_controller=self.controller,
        )  # fmt: skip

    def tick(self) -> list[act.Action]:
        self.t += 1 / 30.0
        mount = gimbal_mount(self.camera.mount, GimbalAttitude(self.t, self.pitch, self.yaw))
        box = _box_of(dataclasses.replace(self.camera, mount=mount), Pose(0.0, 0.0, -HEIGHT_M))
        track = TrackUpdate(1, round(self.t * 30), self.t, self.t, box, 0.9, False, 1.0)
        out = self.step.tick(
            TickInput(self.t, 1 / 30.0, self.telemetry(), self.t, (640, 480), track)
        )
        self.outputs.append(out)
        self._act(out.actions)
        if out.gimbal_command is not None and self.follows_commands and self.reporting:
            self.pitch += out.gimbal_command.pitch_rate_deg_s / 30.0
            self.yaw += out.gimbal_command.yaw_rate_deg_s / 30.0
        return list(out.actions)

    def _act(self, actions: tuple[act.Action, ...] | list[act.Action]) -> None:
        for action in actions:
            if isinstance(action, act.PointGimbal):
                self.controller = GIMBAL_APP_CONTROLS
            elif isinstance(action, act.ReleaseGimbal) and self.controller == GIMBAL_APP_CONTROLS:
                self.controller = ""

    def operate(self, action: str) -> list[act.Action]:
        outcome = self.step.operate(OperatorEvent(self.t, action, {}))
        self._act(outcome.actions)
        return list(outcome.actions)

    def engaged(self) -> list[act.Action]:
        self.operate("select")
        for _ in range(10):
            self.tick()
        actions = self.operate("engage")
        assert self.step.state == FollowState.FOLLOWING, self.step.engage_blocker(self.t)
        return actions


def test_the_step_takes_the_gimbal_on_engage_and_centres_the_target() -> None:
    flight = _Flight()
    actions = flight.engaged()
    kinds = [type(a) for a in actions]
    assert kinds.index(act.StartOffboard) < kinds.index(act.PointGimbal)
    assert not any(o.gimbal_command for o in flight.outputs)  # none before engage
    for _ in range(90):
        flight.tick()
    los = flight.step.estimate.los_pitch_deg  # type: ignore[union-attr]
    truth = -math.degrees(math.atan2(HEIGHT_M - 0.9, math.hypot(*TARGET_NE_M)))
    assert los == pytest.approx(truth, abs=1.0)  # it started 11 deg above, at -20
    deadband = flight.step.config.gimbal.pitch.deadband_deg  # where the loop stops
    assert flight.pitch == pytest.approx(los, abs=deadband + 0.2)
    last = flight.outputs[-1]
    assert abs(last.estimate.error_y_norm) < 0.05  # type: ignore[union-attr]
    released = flight.operate("disengage")
    assert any(isinstance(a, act.ReleaseGimbal) for a in released)
    assert flight.tick() == [] and flight.outputs[-1].gimbal_command is None


def test_a_gimbal_that_stops_reporting_holds_within_a_second() -> None:
    flight = _Flight()
    flight.engaged()
    for _ in range(30):
        flight.tick()
    flight.reporting = False
    stopped_s = flight.t
    for _ in range(60):
        actions = flight.tick()
        if flight.step.state == FollowState.HOLD:
            break
    assert flight.step.state == FollowState.HOLD and flight.t - stopped_s <= 1.0
    kinds = [type(a) for a in actions]
    assert act.SendZero in kinds and act.ReleaseGimbal in kinds
    assert flight.outputs[-1].safe_command.is_zero and flight.outputs[-1].gimbal_command is None
    assert "stopped reporting" in flight.step.supervisor.transitions[-1].reason


def test_another_controller_is_yielded_to_and_not_fought() -> None:
    flight = _Flight()
    flight.engaged()
    for _ in range(10):
        flight.tick()
    flight.controller = "system 255 component 190"
    actions = flight.tick()
    assert any(isinstance(a, act.ReleaseGimbal) for a in actions)
    for _ in range(30):
        assert flight.tick() == [] and flight.outputs[-1].gimbal_command is None
    assert flight.step.state == FollowState.FOLLOWING  # the vehicle goes on following
    assert "taken over by system 255" in flight.step.supervisor.transitions[-1].reason
    assert flight.controller == "system 255 component 190"


def test_engage_is_refused_without_a_gimbal_report() -> None:
    flight = _Flight()
    flight.reporting = False
    flight.operate("select")
    for _ in range(40):
        flight.tick()
    outcome = flight.step.operate(OperatorEvent(flight.t, "engage", {}))
    assert not outcome.accepted and "gimbal" in outcome.reason
    assert flight.step.state == FollowState.TRACKING


def test_a_failed_take_of_control_holds() -> None:
    flight = _Flight()
    actions = flight.engaged()
    point = next(a for a in actions if isinstance(a, act.PointGimbal))
    follow_up = flight.step.action_failed(point, flight.t, "gimbal take_control: DENIED")
    assert flight.step.state == FollowState.HOLD
    assert any(isinstance(a, act.Hold) for a in follow_up)
    flight.tick()
    assert flight.outputs[-1].gimbal_command is None


def test_a_pilot_takeover_releases_the_gimbal() -> None:
    flight = _Flight()
    flight.engaged()
    for _ in range(10):
        flight.tick()
    flight.mode = FlightMode.POSCTL
    kinds = [type(a) for a in flight.tick()]
    assert act.StopSetpoints in kinds and act.ReleaseGimbal in kinds
    assert flight.step.state == FollowState.HOLD and flight.controller == ""


# -- the link's part ------------------------------------------------------------------------


def test_the_controller_is_named_app_nobody_or_by_its_ids() -> None:
    from follow.flight_link.gimbal import controller_name

    own = (1, 195)
    assert controller_name(0, 0, own) == ""
    assert controller_name(1, 195, own) == GIMBAL_APP_CONTROLS
    assert controller_name(255, 190, own) == "system 255 component 190"


def test_the_link_points_the_only_gimbal_or_the_one_named() -> None:
    from types import SimpleNamespace

    from follow.flight_link.gimbal import GimbalLink

    def item(i: int) -> SimpleNamespace:
        return SimpleNamespace(gimbal_id=i, vendor_name="v", model_name="m")

    link = GimbalLink.__new__(GimbalLink)  # the choice alone, without a MAVSDK system
    link.__dict__.update(_lock=threading.Lock(), _wanted_id=None,
                         gimbal_id=None, problem="")  # fmt: skip
    link._choose([item(1)])
    assert link.gimbal_id == 1 and link.problem == ""
    link._choose([item(1), item(2)])
    assert link.gimbal_id is None and "set gimbal.gimbal_id" in link.problem
    link._wanted_id, link.gimbal_id = 2, 2
    link._choose([item(1)])
    assert "gimbal 2 not among" in link.problem
