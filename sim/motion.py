"""Target motion models sampled on a fine time grid.

Every model turns its config and a seeded generator into a :class:`SampledPath`
(positions every ``dt_s`` from t = 0 to the end). Queries interpolate that grid, so a
state is a pure function of time, identical in any call order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.scenario import (
    MAX_TARGET_SPEED_M_S,
    Motion,
    RandomWalkMotion,
    StopAndGoMotion,
    WaypointMotion,
)

__all__ = ["PATH_DT_S", "SampledPath", "sample_motion"]

PATH_DT_S = 0.02
"""Time step of the precomputed paths, seconds."""


@dataclass(frozen=True)
class SampledPath:
    """Positions (N, 2) north/east in metres at ``t = i * dt_s``, with derived fields."""

    dt_s: float
    ne_m: np.ndarray
    vel_ne_m_s: np.ndarray
    heading_rad: np.ndarray  # unwrapped; holds the last moving heading while standing
    distance_m: np.ndarray  # path length walked so far

    @staticmethod
    def from_positions(ne_m: np.ndarray, dt_s: float, heading0_rad: float) -> SampledPath:
        """Derive velocity, heading and distance from sampled positions."""
        ne = np.asarray(ne_m, dtype=float)
        vel = np.gradient(ne, dt_s, axis=0) if len(ne) > 1 else np.zeros_like(ne)
        speed = np.hypot(vel[:, 0], vel[:, 1])
        raw = np.arctan2(vel[:, 1], vel[:, 0])
        heading = np.empty(len(ne))
        last = heading0_rad
        moving = speed > 0.05
        for i in range(len(ne)):  # carry the heading through stops
            if moving[i]:
                last = float(raw[i])
            heading[i] = last
        heading = np.unwrap(heading)
        step = np.hypot(*np.diff(ne, axis=0).T) if len(ne) > 1 else np.zeros(0)
        distance = np.concatenate([[0.0], np.cumsum(step)])
        return SampledPath(dt_s, ne, vel, heading, distance)

    @property
    def end_s(self) -> float:
        """Time of the last sample."""
        return (len(self.ne_m) - 1) * self.dt_s

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        """``(ne_m, vel_ne_m_s, heading_rad, distance_m)`` at time ``t_s`` (clamped).

        Before 0 the first sample holds; after the end the last position holds with zero
        velocity.
        """
        if t_s >= self.end_s:
            i = len(self.ne_m) - 1
            return self.ne_m[i].copy(), np.zeros(2), _wrap(self.heading_rad[i]), self.distance_m[i]
        x = max(t_s, 0.0) / self.dt_s
        i = math.floor(x)
        f = x - i
        ne = self.ne_m[i] * (1 - f) + self.ne_m[i + 1] * f
        vel = self.vel_ne_m_s[i] * (1 - f) + self.vel_ne_m_s[i + 1] * f
        heading = self.heading_rad[i] * (1 - f) + self.heading_rad[i + 1] * f
        dist = self.distance_m[i] * (1 - f) + self.distance_m[i + 1] * f
        return ne, vel, _wrap(heading), float(dist)


def _wrap(angle_rad: float) -> float:
    return float((angle_rad + math.pi) % (2 * math.pi) - math.pi)


def _round_corners(points: np.ndarray, loop: bool, iterations: int = 3) -> np.ndarray:
    """Chaikin corner cutting: smooth turns, endpoints kept on open polylines."""
    pts = points
    for _ in range(iterations):
        if loop:
            a, b = pts, np.roll(pts, -1, axis=0)
        else:
            a, b = pts[:-1], pts[1:]
        q = 0.75 * a + 0.25 * b
        r = 0.25 * a + 0.75 * b
        mid = np.stack([q, r], axis=1).reshape(-1, 2)
        pts = mid if loop else np.vstack([pts[:1], mid, pts[-1:]])
    return pts


def _polyline_at(points: np.ndarray, s_m: np.ndarray, loop: bool) -> np.ndarray:
    """Positions at arc lengths ``s_m`` along the polyline (wrapping when looped)."""
    pts = np.vstack([points, points[:1]]) if loop else points
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if total <= 1e-9:
        return np.repeat(pts[:1], len(s_m), axis=0)
    s = np.mod(s_m, total) if loop else np.clip(s_m, 0.0, total)
    return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], axis=1)


def _loop_start_m(smoothed: np.ndarray, first: np.ndarray) -> float:
    """Arc length of the smoothed loop's vertex nearest the configured first point."""
    i = int(np.argmin(np.hypot(*(smoothed - first).T)))
    seg = np.hypot(*np.diff(smoothed[: i + 1], axis=0).T)
    return float(seg.sum())


def _initial_heading(points: np.ndarray) -> float:
    d = points[1] - points[0]
    return math.atan2(d[1], d[0])


def _waypoints(m: WaypointMotion, t: np.ndarray) -> SampledPath:
    raw = np.asarray(m.points_ne_m, dtype=float)
    pts = _round_corners(raw, m.loop)
    s = m.speed_m_s * np.clip(t - m.start_delay_s, 0.0, None)
    if m.loop:
        s = s + _loop_start_m(pts, raw[0])
    return SampledPath.from_positions(
        _polyline_at(pts, s, m.loop), PATH_DT_S, _initial_heading(pts)
    )


def _stop_and_go(m: StopAndGoMotion, t: np.ndarray, rng: np.random.Generator) -> SampledPath:
    raw = np.asarray(m.points_ne_m, dtype=float)
    pts = _round_corners(raw, m.loop)
    # Phase schedule: go, stop, go, ... with jittered durations.
    goal = np.zeros(len(t))
    t_edge, moving = 0.0, True
    while t_edge < t[-1]:
        base = m.go_s if moving else m.stop_s
        dur = max(base * (1.0 + m.jitter * rng.uniform(-1.0, 1.0)), PATH_DT_S)
        if moving:
            goal[(t >= t_edge) & (t < t_edge + dur)] = 1.0
        t_edge += dur
        moving = not moving
    # Speed follows the schedule with an acceleration limit.
    speed = np.zeros(len(t))
    dv = m.accel_m_s2 * PATH_DT_S
    for i in range(1, len(t)):
        target = goal[i] * m.speed_m_s
        speed[i] = speed[i - 1] + float(np.clip(target - speed[i - 1], -dv, dv))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * PATH_DT_S)])
    if m.loop:
        s = s + _loop_start_m(pts, raw[0])
    return SampledPath.from_positions(
        _polyline_at(pts, s, m.loop), PATH_DT_S, _initial_heading(pts)
    )


def _random_walk(m: RandomWalkMotion, t: np.ndarray, rng: np.random.Generator) -> SampledPath:
    n = len(t)
    ne = np.zeros((n, 2))
    ne[0] = m.start_ne_m
    start = np.asarray(m.start_ne_m, dtype=float)
    heading = math.radians(m.start_heading_deg)
    goal_heading = heading
    next_turn = rng.exponential(m.turn_every_s)
    speed_wander = 0.0
    max_rate = math.radians(m.turn_rate_deg_s) * PATH_DT_S
    for i in range(1, n):
        ti = t[i]
        away = ne[i - 1] - start
        if ti >= next_turn:
            if math.hypot(*away) > m.bounds_radius_m:
                home = math.atan2(-away[1], -away[0])
                goal_heading = home + math.radians(rng.uniform(-30.0, 30.0))
            else:
                goal_heading = heading + math.radians(rng.uniform(-m.max_turn_deg, m.max_turn_deg))
            next_turn = ti + rng.exponential(m.turn_every_s)
        err = _wrap(goal_heading - heading)
        heading += float(np.clip(err, -max_rate, max_rate))
        # Ornstein-Uhlenbeck speed wander with a 3 s time constant.
        speed_wander += -speed_wander * PATH_DT_S / 3.0 + rng.normal() * math.sqrt(
            2 * PATH_DT_S / 3.0
        )
        speed = m.speed_m_s * (1.0 + m.speed_jitter * speed_wander)
        speed = float(np.clip(speed, 0.0, MAX_TARGET_SPEED_M_S))
        ne[i] = ne[i - 1] + speed * PATH_DT_S * np.array([math.cos(heading), math.sin(heading)])
    return SampledPath.from_positions(ne, PATH_DT_S, math.radians(m.start_heading_deg))


def sample_motion(motion: Motion, duration_s: float, rng: np.random.Generator) -> SampledPath:
    """Sample a motion model from 0 to ``duration_s`` (plus one second of margin)."""
    n = math.ceil((duration_s + 1.0) / PATH_DT_S) + 1
    t = np.arange(n) * PATH_DT_S
    if isinstance(motion, WaypointMotion):
        return _waypoints(motion, t)
    if isinstance(motion, StopAndGoMotion):
        return _stop_and_go(motion, t, rng)
    return _random_walk(motion, t, rng)
