"""The visual-servoing controller and its PID, on their own and in a kinematic loop."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from follow.config import (
    ConfigError,
    ControllerConfig,
    LinearAxisConfig,
    SafetyConfig,
    YawAxisConfig,
)
from follow.control.controller import FollowController
from follow.control.pid import Pid, SlewLimiter
from follow.core.types import TargetEstimate, VelocityCommand
from follow.estimation.estimator import wrap_deg

_CLOCK = itertools.count()


def _estimate(
    range_m: float = 12.0,
    bearing_deg: float = 0.0,
    height_m: float = 8.0,
    yaw_deg: float = 0.0,
    vn: float = 0.0,
    ve: float = 0.0,
) -> TargetEstimate:
    return TargetEstimate(
        t_s=next(_CLOCK) * 0.05,  # every estimate is a new sample
        box_xywh_px=(300.0, 200.0, 20.0, 50.0),
        score=0.9,
        bearing_deg=bearing_deg,
        elevation_deg=10.0,
        range_m=range_m,
        range_source="ground",
        error_x_norm=0.0,
        error_y_norm=0.0,
        target_vel_north_m_s=vn,
        target_vel_east_m_s=ve,
        bearing_body_deg=bearing_deg,
        vehicle_height_m=height_m,
        vehicle_yaw_deg=yaw_deg,
    )


def _straight_ahead(t_s: float, range_m: float, target_vn_m_s: float = 0.0) -> TargetEstimate:
    """A target dead ahead of a north-facing vehicle, moving north at ``target_vn_m_s``."""
    return TargetEstimate(
        t_s=t_s, box_xywh_px=(300.0, 200.0, 20.0, 50.0), score=0.9, bearing_deg=0.0,
        elevation_deg=35.0, range_m=range_m, range_source="ground", error_x_norm=0.0,
        error_y_norm=0.0, target_vel_north_m_s=target_vn_m_s, target_vel_east_m_s=0.0,
        bearing_body_deg=0.0, vehicle_yaw_deg=0.0,
    )  # fmt: skip


class KinematicWorld:
    """A point drone that flies its command exactly, and a target on a straight line."""

    def __init__(self, target_vel: tuple[float, float] = (0.0, 0.0)) -> None:
        self.n, self.e, self.h, self.yaw_deg = 0.0, 0.0, 6.0, 40.0
        self.tn, self.te = 15.0, 5.0
        self.tvn, self.tve = target_vel

    def estimate(self) -> TargetEstimate:
        dn, de = self.tn - self.n, self.te - self.e
        bearing = wrap_deg(math.degrees(math.atan2(de, dn)) - self.yaw_deg)
        return _estimate(math.hypot(dn, de), bearing, self.h, self.yaw_deg, self.tvn, self.tve)

    def step(self, cmd: VelocityCommand, dt: float) -> None:
        y = math.radians(self.yaw_deg)
        self.n += (cmd.forward_m_s * math.cos(y) - cmd.right_m_s * math.sin(y)) * dt
        self.e += (cmd.forward_m_s * math.sin(y) + cmd.right_m_s * math.cos(y)) * dt
        self.h -= cmd.down_m_s * dt
        self.yaw_deg = wrap_deg(self.yaw_deg + cmd.yaw_rate_deg_s * dt)
        self.tn += self.tvn * dt
        self.te += self.tve * dt


def _fly(controller: FollowController, world: KinematicWorld, seconds: float) -> None:
    dt = 0.05
    for _ in range(int(seconds / dt)):
        world.step(controller.step(world.estimate(), dt), dt)


@pytest.mark.parametrize("target_vel", [(0.0, 0.0), (1.5, 0.0), (-1.0, 1.0)])
def test_kinematic_loop_converges(target_vel: tuple[float, float]) -> None:
    controller = FollowController(ControllerConfig())
    world = KinematicWorld(target_vel)
    _fly(controller, world, 40.0)
    est = world.estimate()
    assert est.range_m == pytest.approx(controller.config.follow_distance_m, abs=0.5)
    assert abs(est.bearing_body_deg) < 2.0
    assert world.h == pytest.approx(controller.config.follow_height_m, abs=0.3)


def test_lateral_offset_puts_the_drone_on_the_targets_right() -> None:
    controller = FollowController(ControllerConfig(lateral_offset_deg=90.0))
    world = KinematicWorld(target_vel=(1.5, 0.0))  # walking north: its right is east
    _fly(controller, world, 60.0)
    angle = math.degrees(math.atan2(world.e - world.te, world.n - world.tn))
    assert angle == pytest.approx(90.0, abs=10.0)
    assert world.estimate().range_m == pytest.approx(12.0, abs=1.0)


def test_feedforward_matches_the_target_speed() -> None:
    config = ControllerConfig(forward=LinearAxisConfig(max_accel_m_s2=20.0, deadband_m=0.0))
    controller = FollowController(config)
    cmd = VelocityCommand()
    for _ in range(20):
        cmd = controller.step(_estimate(range_m=12.0, yaw_deg=90.0, vn=0.0, ve=2.0), 0.05)
    assert cmd.forward_m_s == pytest.approx(2.0, abs=1e-6)
    assert cmd.right_m_s == pytest.approx(0.0, abs=1e-6)


def test_windup_is_bounded_and_recovers_fast() -> None:
    pid = Pid(kp=0.5, ki=1.0, kd=0.0, output_limit=2.0, integral_limit=0.6)
    for _ in range(2000):
        out = pid.step(100.0, 0.0, 0.05)  # saturated for 100 s
    assert out == 2.0
    assert abs(pid.integral) <= 0.6
    steps = 0
    while pid.step(-1.0, 0.0, 0.05) >= 0.0:
        steps += 1
    assert steps < 15  # without anti-windup this would take minutes


def test_controller_integral_bounded_when_saturated() -> None:
    controller = FollowController()
    for _ in range(4000):
        controller.step(_estimate(range_m=200.0), 0.05)
    limit = controller.config.forward.integral_limit_frac * controller.config.forward.max_speed_m_s
    assert abs(controller.terms["forward"].i) <= limit + 1e-9


def test_no_derivative_kick_on_a_setpoint_change() -> None:
    pid = Pid(kp=1.0, ki=0.0, kd=5.0, output_limit=100.0, integral_limit=0.0)
    for _ in range(10):
        pid.step(10.0, 8.0, 0.05)
    before = pid.last
    pid.step(10.0, 4.0, 0.05)  # setpoint jumps, measurement steady
    assert pid.last.d == pytest.approx(before.d, abs=1e-12)
    assert pid.last.output - before.output == pytest.approx(4.0)


def test_controller_setpoint_change_has_no_kick() -> None:
    axis = LinearAxisConfig(kp_per_s=0.2, kd=3.0, deadband_m=0.0, max_accel_m_s2=20.0)
    controller = FollowController(ControllerConfig(forward=axis, feedforward_gain=0.0))
    for _ in range(10):
        first = controller.step(_estimate(range_m=14.0), 0.05)
    controller.set_param("follow_distance_m", 10.0)
    second = controller.step(_estimate(range_m=14.0), 0.05)
    assert controller.terms["forward"].d == pytest.approx(0.0, abs=1e-12)
    assert second.forward_m_s - first.forward_m_s == pytest.approx(0.2 * 2.0)


def test_derivative_is_filtered() -> None:
    raw = Pid(kp=0.0, ki=0.0, kd=1.0, output_limit=1e6, integral_limit=0.0, d_filter_tau_s=0.0)
    smooth = Pid(kp=0.0, ki=0.0, kd=1.0, output_limit=1e6, integral_limit=0.0, d_filter_tau_s=0.5)
    for pid in (raw, smooth):
        pid.step(0.0, 0.0, 0.05)
        pid.step(1.0, 0.0, 0.05)  # one-sample step in the measurement
    assert raw.last.d == pytest.approx(20.0)
    assert 0.0 < smooth.last.d < 3.0


def test_repeated_sample_holds_the_derivative() -> None:
    pid = Pid(kp=0.0, ki=0.0, kd=1.0, output_limit=1e6, integral_limit=0.0, d_filter_tau_s=0.0)
    pid.step(0.0, 0.0, 0.05)
    pid.step(0.0, 0.0, 0.05, new_sample=False)
    pid.step(1.0, 0.0, 0.05)  # the new sample came 0.1 s after the previous one
    assert pid.last.d == pytest.approx(10.0)
    pid.step(1.0, 0.0, 0.05, new_sample=False)
    assert pid.last.d == pytest.approx(10.0)


def test_controller_sees_a_repeated_estimate_as_one_sample() -> None:
    axis = LinearAxisConfig(
        kp_per_s=0.0, kd=1.0, d_filter_tau_s=0.0, deadband_m=0.0, max_accel_m_s2=20.0
    )
    controller = FollowController(ControllerConfig(forward=axis, feedforward_gain=0.0))
    first = _estimate(range_m=12.0)
    controller.step(first, 0.05)
    controller.step(first, 0.05)
    assert controller.terms["forward"].d == 0.0
    controller.step(
        TargetEstimate(**{**first.__dict__, "t_s": first.t_s + 0.1, "range_m": 13.0}), 0.05
    )
    assert controller.terms["forward"].d == pytest.approx(10.0)


def test_deadband_is_continuous() -> None:
    pid = Pid(kp=1.0, ki=0.0, kd=0.0, output_limit=10.0, integral_limit=0.0, deadband=0.5)
    assert pid.step(0.4, 0.0, 0.05) == 0.0
    assert pid.step(0.6, 0.0, 0.05) == pytest.approx(0.1)
    assert pid.step(-2.0, 0.0, 0.05) == pytest.approx(-1.5)


def test_slew_and_output_limits_hold_for_random_estimates() -> None:
    c = ControllerConfig()
    controller = FollowController(c)
    rng = random.Random(7)
    prev = VelocityCommand()
    for _ in range(3000):
        dt = rng.uniform(0.01, 0.2)
        est = _estimate(
            rng.uniform(0, 200),
            rng.uniform(-180, 180),
            rng.uniform(0, 100),
            rng.uniform(-180, 180),
            rng.uniform(-20, 20),
            rng.uniform(-20, 20),
        )
        cmd = controller.step(est if rng.random() > 0.05 else None, dt)
        if cmd.is_zero:
            prev = cmd
            continue
        assert abs(cmd.forward_m_s - prev.forward_m_s) <= c.forward.max_accel_m_s2 * dt + 1e-9
        assert abs(cmd.right_m_s - prev.right_m_s) <= c.right_max_accel_m_s2 * dt + 1e-9
        assert abs(cmd.down_m_s - prev.down_m_s) <= c.vertical.max_accel_m_s2 * dt + 1e-9
        assert abs(cmd.yaw_rate_deg_s - prev.yaw_rate_deg_s) <= c.yaw.max_accel_deg_s2 * dt + 1e-9
        assert abs(cmd.forward_m_s) <= c.forward.max_speed_m_s
        assert abs(cmd.right_m_s) <= c.right_max_speed_m_s
        assert abs(cmd.down_m_s) <= c.vertical.max_speed_m_s
        assert abs(cmd.yaw_rate_deg_s) <= c.yaw.max_rate_deg_s
        prev = cmd


@pytest.mark.parametrize(
    "estimate",
    [
        None,
        _estimate(range_m=math.nan),
        _estimate(range_m=math.inf),
        TargetEstimate(**{**_estimate().__dict__, "valid": False}),
    ],
)
def test_no_or_bad_estimate_gives_zero_at_once(estimate: TargetEstimate | None) -> None:
    controller = FollowController()
    for _ in range(40):
        controller.step(_estimate(range_m=20.0, bearing_deg=20.0), 0.05)
    assert not controller.last_command.is_zero
    assert controller.step(estimate, 0.05).is_zero
    assert controller.terms["forward"].i == 0.0


def test_nan_bearing_and_height_do_not_leak() -> None:
    controller = FollowController()
    est = TargetEstimate(
        **{
            **_estimate(range_m=12.0).__dict__,
            "bearing_body_deg": math.nan,
            "bearing_deg": 5.0,
            "vehicle_height_m": math.nan,
            "target_vel_north_m_s": math.nan,
        }
    )
    for _ in range(20):
        cmd = controller.step(est, 0.05)
    assert cmd.is_finite and cmd.yaw_rate_deg_s > 0.0 and cmd.down_m_s == 0.0


def test_bad_dt() -> None:
    controller = FollowController()
    first = controller.step(_estimate(range_m=20.0), 0.05)
    assert controller.step(_estimate(range_m=20.0), 0.0) == first
    assert controller.step(_estimate(range_m=20.0), math.nan).is_zero


def test_set_param_validates_and_changes_nothing_on_error() -> None:
    controller = FollowController()
    controller.set_param("yaw.kp_per_s", 2.0)
    assert controller.config.yaw.kp_per_s == 2.0
    assert controller.params()["yaw.kp_per_s"] == 2.0
    before = controller.config
    for name, value in [
        ("yaw.kp_per_s", 1e3),
        ("follow_distance_m", "far"),
        ("nope", 1.0),
        ("forward.max_speed_m_s", -1.0),
    ]:
        with pytest.raises(ConfigError) as info:
            controller.set_param(name, value)
        assert name in str(info.value)
        assert controller.config is before


def test_set_param_respects_the_safety_envelope() -> None:
    safety = SafetyConfig(min_height_m=3.0, max_height_m=30.0, max_target_distance_m=25.0)
    controller = FollowController(ControllerConfig(), safety)
    controller.set_param("follow_height_m", 20.0)
    with pytest.raises(ConfigError, match=r"follow_height_m must lie within 3\.\.30"):
        controller.set_param("follow_height_m", 40.0)
    with pytest.raises(ConfigError, match="follow_distance_m must be below 25"):
        controller.set_param("follow_distance_m", 30.0)
    assert controller.config.follow_height_m == 20.0
    assert controller.config.follow_distance_m == 12.0


def test_set_param_takes_effect() -> None:
    controller = FollowController(ControllerConfig(yaw=YawAxisConfig(deadband_deg=0.0)))
    controller.step(_estimate(bearing_deg=10.0), 0.05)
    controller.reset()
    controller.set_param("yaw.max_rate_deg_s", 5.0)
    for _ in range(50):
        cmd = controller.step(_estimate(bearing_deg=60.0), 0.05)
    assert cmd.yaw_rate_deg_s == pytest.approx(5.0)


def test_slew_limiter() -> None:
    limiter = SlewLimiter(max_rate=2.0)
    assert limiter.step(10.0, 0.1) == pytest.approx(0.2)
    assert limiter.step(math.nan, 0.1) == pytest.approx(0.0)
    assert limiter.step(5.0, 0.0) == pytest.approx(0.0)


def _range_after_closing(config: ControllerConfig, tracking: float = 0.78) -> list[float]:
    """A target walking away at 1.4 m/s, the drone 15 m behind at rest, a vehicle that
    achieves ``tracking`` of the commanded speed (the sim's PX4 under-tracking) with a
    0.3 s lag; 45 s at 30 Hz. Returns the range at each tick."""
    controller = FollowController(config)
    dt, target_n, drone_n, drone_v = 1.0 / 30.0, 15.0, 0.0, 0.0
    ranges = []
    for k in range(int(45 / dt)):
        target_n += 1.4 * dt
        estimate = _straight_ahead(k * dt, target_n - drone_n, 1.4)
        command = controller.step(estimate, dt)
        drone_v += (tracking * command.forward_m_s - drone_v) * dt / 0.3
        drone_n += drone_v * dt
        ranges.append(target_n - drone_n)
    return ranges


def test_no_steady_range_bias_after_closing_in_on_an_under_tracking_vehicle() -> None:
    # The range bias seen in the sim (steady state ~0.8 m short of the follow distance):
    # the integral wound up while closing in from 15 m and integrated the deadbanded
    # error, so it neither unwound in time nor removed the under-tracking offset.
    # What is left is a slow cycle of about +-0.3 m (period ~20 s): the 0.2 m deadband,
    # with the integral carrying the 22 % the vehicle does not fly (no speed ratio is
    # learned here). A 15 s window, shorter than the cycle, has a mean of about -0.1 m.
    ranges = _range_after_closing(ControllerConfig())
    steady = ranges[-15 * 30 :]
    mean_error = sum(steady) / len(steady) - 12.0
    assert abs(mean_error) < 0.15, mean_error
    assert max(abs(r - 12.0) for r in steady) < 0.4, steady
    assert min(ranges) > 12.0 - 0.6, min(ranges)  # no deep overshoot toward the target


def test_speed_compensation_scales_the_horizontal_command_within_bounds() -> None:
    config = ControllerConfig(
        forward=LinearAxisConfig(max_accel_m_s2=20.0, deadband_m=0.0, max_speed_m_s=6.0),
        right_max_accel_m_s2=20.0,
    )
    target = {"range_m": 12.0, "yaw_deg": 0.0, "vn": 2.0, "ve": 1.0}

    def settled(controller: FollowController) -> VelocityCommand:
        cmd = VelocityCommand()
        for _ in range(40):
            cmd = controller.step(_estimate(**target), 0.05)
        return cmd

    plain = settled(FollowController(config))
    assert (plain.forward_m_s, plain.right_m_s) == pytest.approx((2.0, 1.0), abs=1e-6)
    slow = FollowController(config)
    slow.set_vehicle_speed_ratio(0.8)
    assert slow.speed_compensation == pytest.approx(1.25)
    cmd = settled(slow)
    assert (cmd.forward_m_s, cmd.right_m_s) == pytest.approx((2.5, 1.25), abs=1e-6)
    assert cmd.down_m_s == pytest.approx(plain.down_m_s)  # only the horizontal axes
    assert cmd.yaw_rate_deg_s == pytest.approx(plain.yaw_rate_deg_s)
    slow.set_vehicle_speed_ratio(0.2)  # bounded by max_speed_compensation (1.4)
    assert slow.speed_compensation == pytest.approx(1.4)
    target["vn"] = 5.0  # 5 x 1.4 = 7 m/s: the output limit still binds
    assert settled(slow).forward_m_s == pytest.approx(6.0)
    slow.set_vehicle_speed_ratio(math.nan)
    assert slow.speed_compensation == 1.0
    off = FollowController(config.model_copy(update={"speed_compensation": False}))
    off.set_vehicle_speed_ratio(0.5)
    assert off.speed_compensation == 1.0


def test_fast_target_is_held_once_the_vehicles_speed_ratio_is_learned() -> None:
    # An 8 m/s target ahead of a vehicle that flies 0.78 of each command: without the
    # compensation the loop sits metres behind (the P term must make up 22 % of the
    # speed); with the ratio learned in flight it holds the follow distance.
    from follow.estimation.speed_ratio import SpeedRatioEstimator

    def mean_steady_error(compensate: bool) -> float:
        config = ControllerConfig(
            speed_compensation=compensate,
            forward=LinearAxisConfig(
                kp_per_s=0.6, ki_per_s2=0.15, kd=0.1, integral_band=1.0, max_speed_m_s=14.0,
                max_accel_m_s2=4.0,
            ),
        )  # fmt: skip
        controller, ratio = FollowController(config), SpeedRatioEstimator()
        dt, drone_n, drone_v, target_n = 1.0 / 30.0, 0.0, 0.0, 15.0
        errors = []
        for k in range(int(60 / dt)):
            target_n += 8.0 * dt
            estimate = _straight_ahead(k * dt, target_n - drone_n, 8.0)
            command = controller.step(estimate, dt)
            drone_v += (0.78 * command.forward_m_s - drone_v) * dt / 0.35
            drone_n += drone_v * dt
            ratio.update(k * dt, command.forward_m_s, 0.0, drone_v, 0.0)
            controller.set_vehicle_speed_ratio(ratio.ratio)
            if k * dt > 40.0:
                errors.append(target_n - drone_n - 12.0)
        return sum(errors) / len(errors)

    assert mean_steady_error(compensate=False) > 2.0
    assert abs(mean_steady_error(compensate=True)) < 0.5


def test_planned_approach_closes_without_overshoot_within_its_limits() -> None:
    # From 18 m to the 12 m follow distance on a static target, a vehicle that flies its
    # command through a 0.35 s lag: the setpoint moves at most 1.5 m/s, its speed changes
    # by at most 0.5 m/s^2, and the range arrives without passing through the distance.
    config = ControllerConfig(approach_speed_m_s=1.5, approach_accel_m_s2=0.5)
    controller = FollowController(config)
    dt, drone_n, drone_v = 1.0 / 30.0, 0.0, 0.0
    ranges, setpoints, closings = [], [], []
    for k in range(int(30 / dt)):
        estimate = _straight_ahead(k * dt, 18.0 - drone_n)
        command = controller.step(estimate, dt)
        setpoint_m, closing_m_s = controller.range_setpoint
        setpoints.append(setpoint_m)
        closings.append(closing_m_s)
        drone_v += (command.forward_m_s - drone_v) * dt / 0.35
        drone_n += drone_v * dt
        ranges.append(18.0 - drone_n)
    assert max(closings) <= 1.5 + 1e-9
    steps = [abs(b - a) for a, b in itertools.pairwise(closings)]
    assert max(steps) <= 0.5 * dt + 1e-9
    assert setpoints[-1] == pytest.approx(12.0)
    assert min(ranges) > 12.0 - 0.2, min(ranges)  # no overshoot past the distance
    assert ranges[-1] == pytest.approx(12.0, abs=0.25)
    # Without a plan the same loop dives past the distance.
    plain = FollowController(ControllerConfig())
    drone_n = drone_v = 0.0
    lowest = 18.0
    for k in range(int(30 / dt)):
        estimate = _straight_ahead(k * dt, 18.0 - drone_n)
        command = plain.step(estimate, dt)
        drone_v += (command.forward_m_s - drone_v) * dt / 0.35
        drone_n += drone_v * dt
        lowest = min(lowest, 18.0 - drone_n)
    assert lowest < min(ranges) - 0.2, (lowest, min(ranges))


def test_pid_holds_its_integral_when_told_not_to_integrate() -> None:
    pid = Pid(kp=0.0, ki=1.0, kd=0.0, output_limit=10.0, integral_limit=5.0)
    for _ in range(10):
        pid.step(1.0, 0.0, 0.1)
    held = pid.integral
    assert held == pytest.approx(1.0)
    for _ in range(10):
        assert pid.step(1.0, 0.0, 0.1, integrate=False) == pytest.approx(held)
    assert pid.integral == held
    pid.shift_integral(10.0)  # a bumpless transfer stays within the integral's limit
    assert pid.integral == pytest.approx(5.0)
    pid.shift_integral(math.nan)
    assert pid.integral == pytest.approx(5.0)


def test_integral_gives_up_its_share_when_the_speed_ratio_arrives() -> None:
    # A walker followed by a vehicle flying 0.78 of its commands, before the ratio is known:
    # the forward integral makes up the missing speed. When the ratio arrives, counting
    # that share twice dived 0.8 m past the follow distance (to 11.2 m); now the integral
    # gives it up and the range stays within 0.4 m.
    controller = FollowController(ControllerConfig())
    dt, drone_n, drone_v, target_n = 1.0 / 30.0, 0.0, 0.0, 12.5
    integral_before, lowest_after = 0.0, math.inf
    for k in range(int(60 / dt)):
        if k == int(30 / dt):
            integral_before = controller.terms["forward"].i
            controller.set_vehicle_speed_ratio(0.78)
        target_n += 1.4 * dt
        estimate = _straight_ahead(k * dt, target_n - drone_n, 1.4)
        command = controller.step(estimate, dt)
        drone_v += (0.78 * command.forward_m_s - drone_v) * dt / 0.35
        drone_n += drone_v * dt
        if k >= int(30 / dt):
            lowest_after = min(lowest_after, target_n - drone_n)
    assert integral_before > 0.3  # it was carrying the missing speed
    assert lowest_after > 12.0 - 0.4, lowest_after
