"""Unit tests of the multicopter dynamics (no threads, no network)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.dynamics import (
    ControlTarget,
    DynamicsConfig,
    DynamicsError,
    Multicopter,
    WindConfig,
)

DT_S = 0.01


def _airborne(
    config: DynamicsConfig | None = None,
    wind: WindConfig | None = None,
    seed: int = 0,
    height_m: float = 10.0,
) -> Multicopter:
    m = Multicopter(config, wind, seed=seed)
    m.set_motors(True)
    m.set_target(ControlTarget(hold_north_m=0.0, hold_east_m=0.0, hold_down_m=-height_m))
    _run(m, 15.0)
    return m


def _run(m: Multicopter, seconds: float) -> list:
    states = []
    for _ in range(round(seconds / DT_S)):
        m.step(DT_S)
        states.append(m.state())
    return states


def test_bad_config_values_are_rejected_with_the_field_name() -> None:
    with pytest.raises(DynamicsError, match="max_accel_xy_m_s2"):
        DynamicsConfig(max_accel_xy_m_s2=0.0)
    with pytest.raises(DynamicsError, match="speed_tracking_ratio"):
        DynamicsConfig(speed_tracking_ratio=-1.0)
    with pytest.raises(DynamicsError, match="gust_tau_s"):
        WindConfig(gust_tau_s=0.0)
    with pytest.raises(DynamicsError, match="dt_s"):
        Multicopter().step(0.0)


def test_position_hold_climbs_to_the_target_without_overshoot() -> None:
    m = Multicopter()
    m.set_motors(True)
    m.set_target(
        ControlTarget(hold_north_m=0.0, hold_east_m=0.0, hold_down_m=-5.0, max_climb_m_s=1.5)
    )
    states = _run(m, 10.0)
    assert states[-1].height_m == pytest.approx(5.0, abs=0.05)
    assert max(s.height_m for s in states) < 5.3
    assert max(-s.vel_down_m_s for s in states) <= 1.5 + 1e-6


def test_offboard_velocity_is_under_tracked_by_the_configured_ratio() -> None:
    for ratio in (0.78, 1.0):
        m = _airborne(DynamicsConfig(speed_tracking_ratio=ratio, altitude_drift_std_m_s=0.0))
        m.set_target(ControlTarget(vel_north_m_s=2.0, offboard_velocity=True))
        states = _run(m, 5.0)
        assert states[-1].vel_north_m_s == pytest.approx(2.0 * ratio, rel=0.01)


def test_acceleration_and_jerk_stay_within_their_limits() -> None:
    config = DynamicsConfig(altitude_drift_std_m_s=0.0)
    m = _airborne(config)
    m.set_target(ControlTarget(vel_north_m_s=10.0, vel_east_m_s=-5.0, offboard_velocity=True))
    states = _run(m, 4.0)
    m.set_target(ControlTarget(vel_north_m_s=-10.0, offboard_velocity=True))
    states += _run(m, 4.0)
    vel = np.array([[s.vel_north_m_s, s.vel_east_m_s] for s in states])
    acc = np.diff(vel, axis=0) / DT_S
    jerk = np.diff(acc, axis=0) / DT_S
    assert np.linalg.norm(acc, axis=1).max() <= config.max_accel_xy_m_s2 * 1.02
    assert np.abs(jerk).max() <= config.max_jerk_xy_m_s3 * 1.02
    speed = np.linalg.norm(vel, axis=1)
    assert speed.max() <= config.max_speed_xy_m_s + 1e-6


def test_tilt_follows_acceleration_and_leans_into_the_wind() -> None:
    m = _airborne(DynamicsConfig(altitude_drift_std_m_s=0.0))
    m.set_target(ControlTarget(vel_north_m_s=5.0, offboard_velocity=True))
    states = _run(m, 0.5)
    assert states[-1].pitch_rad < -math.radians(5.0)  # nose down to accelerate forward
    assert abs(states[-1].roll_rad) < 1e-6
    windy = _airborne(wind=WindConfig(mean_east_m_s=6.0))
    s = windy.state()
    assert s.roll_rad < -math.radians(3.0)  # wind blows east: thrust pushes west (roll left)
    assert math.hypot(s.north_m, s.east_m) < 0.05  # steady wind is rejected


def test_yaw_rate_is_tracked_and_limited() -> None:
    config = DynamicsConfig()
    m = _airborne(config)
    m.set_target(ControlTarget(yaw_rate_rad_s=math.radians(30.0), offboard_velocity=True))
    states = _run(m, 2.0)
    assert math.degrees(states[-1].yaw_rate_rad_s) == pytest.approx(30.0, rel=0.01)
    m.set_target(ControlTarget(yaw_rate_rad_s=math.radians(1000.0), offboard_velocity=True))
    states = _run(m, 3.0)
    assert (
        max(math.degrees(abs(s.yaw_rate_rad_s)) for s in states) <= config.max_yaw_rate_deg_s + 1e-6
    )
    rates = np.array([s.yaw_rate_rad_s for s in states])
    assert np.abs(np.diff(rates) / DT_S).max() <= math.radians(config.max_yaw_accel_deg_s2) * 1.01


def test_altitude_drifts_when_down_is_zero_and_not_when_disabled() -> None:
    drifts = []
    for seed in range(8):
        m = _airborne(seed=seed)
        h0 = m.state().height_m
        m.set_target(ControlTarget(vel_north_m_s=2.0, offboard_velocity=True))
        drifts.append(_run(m, 10.0)[-1].height_m - h0)
    assert np.std(drifts) > 0.2  # a real PX4 drifted by metres over 10 s
    assert max(abs(d) for d in drifts) < 5.0
    ideal = _airborne(DynamicsConfig.ideal())
    h0 = ideal.state().height_m
    ideal.set_target(ControlTarget(vel_north_m_s=2.0, offboard_velocity=True))
    assert _run(ideal, 10.0)[-1].height_m == pytest.approx(h0, abs=1e-6)


def test_gusts_disturb_the_hold_deterministically_from_the_seed() -> None:
    gusty = WindConfig(mean_north_m_s=2.0, gust_std_m_s=3.0, gust_tau_s=1.0)

    def trace(seed: int) -> np.ndarray:
        m = _airborne(wind=gusty, seed=seed)
        return np.array([[s.north_m, s.east_m] for s in _run(m, 10.0)])

    a, b, c = trace(1), trace(1), trace(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    excursion = np.linalg.norm(a, axis=1).max()
    assert 0.05 < excursion < 10.0


def test_unpowered_vehicle_falls_and_rests_on_the_ground() -> None:
    m = _airborne(height_m=5.0)
    m.set_motors(False)
    states = _run(m, 3.0)
    assert states[-1].on_ground and states[-1].down_m == 0.0
    assert max(s.vel_down_m_s for s in states) > 5.0


def test_armed_on_the_ground_does_not_slide_or_turn() -> None:
    m = Multicopter(start_yaw_rad=1.0)
    m.set_motors(True)
    m.set_target(ControlTarget(vel_north_m_s=3.0, yaw_rate_rad_s=1.0, offboard_velocity=True))
    s = _run(m, 2.0)[-1]
    assert s.on_ground and s.north_m == 0.0 and s.yaw_rad == pytest.approx(1.0)
