"""Run figures stay bounded over a long flight and stay right."""

from __future__ import annotations

import math

import pytest

from follow.core.types import FollowState
from follow.outputs.metrics import DecimatedSeries, RunMetrics, TrajectorySample


def test_decimated_series_stays_bounded_and_spans_the_whole_run() -> None:
    series: DecimatedSeries[int] = DecimatedSeries(100)
    for i in range(100_000):
        series.append(i)
    assert len(series) < 100
    assert series.items[0] == 0 and series.items[-1] > 99_000
    gaps = {b - a for a, b in zip(series.items, series.items[1:], strict=False)}
    assert gaps == {series.stride}


def _sample(t_s: float, distance_m: float) -> TrajectorySample:
    return TrajectorySample(
        t_s, FollowState.FOLLOWING, (0.0, 0.0), 10.0, (1.0, 1.0), distance_m, 0.0
    )


def test_an_hour_at_30_hz_keeps_memory_bounded_and_figures_exact() -> None:
    m = RunMetrics(follow_distance_m=12.0, max_samples=2000)
    m.on_state(0.0, FollowState.FOLLOWING)
    ticks = 3600 * 30
    for i in range(ticks):
        t = i / 30.0
        m.add_sample(_sample(t, 12.0 + (1.0 if i % 2 else -1.0)))
        m.on_setpoint(t, t - 0.05)
    m.on_setpoint(ticks / 30.0 + 0.2, None)  # one late setpoint
    out = m.summary(ticks / 30.0 + 0.2)
    assert len(m.samples) < 2000 and len(m.frame_to_setpoint_ms) < 2000
    assert out["distance_error_rms_m"] == pytest.approx(1.0)
    assert out["setpoints_sent"] == ticks + 1
    assert out["setpoint_largest_gap_ms"] == pytest.approx(200.0 + 1000 / 30, rel=1e-6)
    assert out["frame_to_setpoint_latency_ms_p50"] == pytest.approx(50.0)
    assert math.isclose(out["state_durations_s"]["FOLLOWING"], ticks / 30.0 + 0.2)


def test_state_durations_and_losses() -> None:
    m = RunMetrics(follow_distance_m=12.0)
    changes = [
        (0.0, FollowState.TRACKING),
        (1.0, FollowState.FOLLOWING),
        (3.0, FollowState.LOST),
        (3.5, FollowState.FOLLOWING),
        (4.0, FollowState.LOST),
    ]
    for t, s in changes:
        m.on_state(t, s)
    d = m.state_durations_s(5.0)
    assert d["TRACKING"] == 1.0 and d["FOLLOWING"] == 2.5 and d["LOST"] == 1.5
    assert m.track_losses == 2


def test_steady_state_settle_time_and_fly_away_figures() -> None:
    m = RunMetrics(follow_distance_m=12.0, settle_s=10.0)
    m.on_state(0.0, FollowState.TRACKING)
    m.on_state(2.0, FollowState.FOLLOWING)  # engage at 2 s
    for i in range(0, 301):  # 30 s at 10 Hz after engage
        t = 2.0 + i / 10.0
        error = 4.0 * math.exp(-(t - 2.0) / 2.0)  # closing from 16 m to 12 m
        if 20.0 <= t < 20.5:
            error = 1.5  # a late excursion out of the band
        sample = TrajectorySample(t, FollowState.FOLLOWING, (0.0, 0.0), 8.0, (1.0, 1.0),
                                  12.0 + error, 0.0, speed_m_s=3.0 + error)  # fmt: skip
        m.add_sample(sample)
    m.on_state(32.05, FollowState.LOST)  # the target gone: a stop, the vehicle coasts on
    m.add_sample(TrajectorySample(32.1, FollowState.LOST, (0.0, 0.0), 8.0, None, 30.0, 0.0))
    out = m.summary(32.2)
    assert out["settle_time_s"] == pytest.approx(20.5 - 2.0)
    assert out["distance_error_max_m"] == pytest.approx(1.5)
    steady = [1.5 if 20.0 <= 2.0 + i / 10 < 20.5 else 4.0 * math.exp(-(i / 10) / 2.0)
              for i in range(100, 301)]  # fmt: skip
    expected = math.sqrt(sum(e * e for e in steady) / len(steady))
    assert out["steady_state_distance_error_rms_m"] == pytest.approx(expected)
    assert out["max_speed_m_s"] == pytest.approx(7.0)
    assert out["max_distance_to_target_m"] == pytest.approx(30.0)
    assert out["max_distance_following_m"] == pytest.approx(16.0)
    assert out["engage_fall_back_m"] == pytest.approx(0.0)  # closing from the first sample
    never = RunMetrics(follow_distance_m=12.0)
    never.on_state(0.0, FollowState.FOLLOWING)
    never.add_sample(TrajectorySample(1.0, FollowState.FOLLOWING, (0, 0), 8, None, 15.0, 0.0))
    assert never.summary(2.0)["settle_time_s"] is None
