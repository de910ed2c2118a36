"""The vehicle's speed ratio, learned from steady flight under our commands."""

from __future__ import annotations

import math

import pytest

from follow.estimation.speed_ratio import SpeedRatioEstimator

DT_S = 1.0 / 30.0


def _fly(
    estimator: SpeedRatioEstimator,
    command_at: object,
    seconds: float,
    ratio: float,
    t0_s: float = 0.0,
    lag_s: float = 0.35,
) -> float:
    """A vehicle that flies ``ratio`` of each command through a first-order lag."""
    vn = ve = 0.0
    t = t0_s
    for _ in range(int(seconds / DT_S)):
        cn, ce = command_at(t)  # type: ignore[operator]
        vn += (ratio * cn - vn) * DT_S / lag_s
        ve += (ratio * ce - ve) * DT_S / lag_s
        t += DT_S
        estimator.update(t, cn, ce, vn, ve)
    return t


def _turning(speed_m_s: float, period_s: float = 60.0) -> object:
    """A command that holds its speed and turns slowly (one turn per ``period_s``)."""

    def command(t: float) -> tuple[float, float]:
        a = 2.0 * math.pi * t / period_s
        return speed_m_s * math.cos(a), speed_m_s * math.sin(a)

    return command


@pytest.mark.parametrize("ratio", [0.78, 1.1])
def test_learns_the_ratio_from_steady_commands(ratio: float) -> None:
    estimator = SpeedRatioEstimator()
    _fly(estimator, _turning(3.0), 15.0, ratio)
    assert estimator.ratio == pytest.approx(ratio, abs=0.03)


def test_no_correction_without_evidence() -> None:
    estimator = SpeedRatioEstimator()
    assert estimator.ratio == 1.0
    _fly(estimator, _turning(0.5), 15.0, 0.5)  # too slow to say anything
    assert estimator.ratio == 1.0

    def stepping(t: float) -> tuple[float, float]:  # a new command every 0.5 s
        return (3.0 if int(t * 2) % 2 else 1.5), 0.0

    _fly(estimator, stepping, 15.0, 0.5)
    assert estimator.ratio == 1.0
    assert estimator.evidence_s == 0.0


def test_ratio_is_bounded() -> None:
    estimator = SpeedRatioEstimator(min_ratio=0.6, max_ratio=1.3)
    _fly(estimator, _turning(3.0), 10.0, 0.0)  # a vehicle that does not move
    assert estimator.ratio == 0.6
    _fly(estimator, _turning(3.0), 60.0, 3.0, t0_s=10.0)
    assert estimator.ratio == 1.3


def test_interrupt_keeps_the_ratio_and_waits_for_a_new_steady_window() -> None:
    estimator = SpeedRatioEstimator()
    t = _fly(estimator, _turning(3.0), 15.0, 0.8)
    learned, evidence = estimator.ratio, estimator.evidence_s
    estimator.interrupt()
    assert estimator.ratio == learned
    # Just after the interruption (less than steady_s of history) nothing new counts.
    _fly(estimator, _turning(3.0), 0.5, 0.2, t0_s=t)
    assert estimator.evidence_s < evidence
    assert estimator.ratio == pytest.approx(learned, abs=1e-9)


def test_bad_samples_are_ignored() -> None:
    estimator = SpeedRatioEstimator()
    t = _fly(estimator, _turning(3.0), 10.0, 0.8)
    before = estimator.ratio
    estimator.update(t + DT_S, math.nan, 0.0, 3.0, 0.0)
    estimator.update(t - 1.0, 3.0, 0.0, 30.0, 0.0)  # time going back
    estimator.update(t + 2 * DT_S, 3.0, 0.0, math.inf, 0.0)
    assert estimator.ratio == before


def test_bounds_must_hold_one() -> None:
    with pytest.raises(ValueError, match="bounds"):
        SpeedRatioEstimator(min_ratio=1.1)


def test_learns_through_a_noisy_command() -> None:
    # A walker's follow command: 1.8 m/s with the tracker's noise on it (0.3 m/s each
    # 30 Hz tick); the vehicle's lag smooths it, and so does the estimate's model.
    import random

    rng = random.Random(3)
    estimator = SpeedRatioEstimator()
    _fly(estimator, lambda t: (1.8 + rng.gauss(0.0, 0.3), 0.2), 20.0, 0.78)
    assert estimator.evidence_s > 5.0
    assert estimator.ratio == pytest.approx(0.78, abs=0.03)


def test_observe_learns_from_new_position_samples_while_flying_ours() -> None:
    from follow.core.types import Telemetry, VelocityCommand

    estimator = SpeedRatioEstimator()
    command = VelocityCommand(forward_m_s=3.0, right_m_s=0.0, down_m_s=0.0, yaw_rate_deg_s=0.0)
    previous = Telemetry()
    for k in range(1, 200):  # heading east: the body command is an east velocity
        tel = Telemetry(yaw_deg=90.0, vel_east_m_s=2.4, t_position_s=k * DT_S)
        estimator.observe(tel, previous, command, flying_ours=True)
        estimator.observe(tel, tel, command, flying_ours=True)  # no new sample: ignored
        previous = tel
    assert estimator.ratio == pytest.approx(0.8, abs=0.01)
    evidence = estimator.evidence_s
    estimator.observe(
        Telemetry(yaw_deg=90.0, t_position_s=300 * DT_S), previous, command, flying_ours=False
    )
    assert estimator.evidence_s == evidence  # interrupted, nothing learned from HOLD


def test_initial_ratio_holds_until_measured() -> None:
    estimator = SpeedRatioEstimator(initial_ratio=0.78)
    assert estimator.ratio == 0.78
    _fly(estimator, _turning(3.0), 15.0, 0.9)
    assert estimator.ratio == pytest.approx(0.9, abs=0.03)
    with pytest.raises(ValueError, match="initial_ratio"):
        SpeedRatioEstimator(initial_ratio=2.0)
