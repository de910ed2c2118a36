"""A chase camera computed from the target's path: the pose to render from without an
autopilot (dataset export, the ``follow sim render`` previews, the benchmark).

The camera flies at ``altitude_m`` behind the target along its smoothed direction of
travel, at the ground distance that puts the target near the image centre, and looks at
it; optional slow seeded wobbles in yaw and range move the target around the frame.
Every pose is a pure function of time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from follow.core import Pose
from sim.world import World

__all__ = ["ChaseCamera", "ChaseConfig"]


@dataclass(frozen=True)
class ChaseConfig:
    """Chase geometry: height, stand-off, smoothing and wobble (all optional)."""

    altitude_m: float = 10.0
    distance_m: float | None = None  # ground stand-off; None: centre the target
    smoothing_s: float = 3.0
    yaw_wobble_deg: float = 0.0
    range_wobble: float = 0.0  # relative stand-off swing, 0..0.9
    wobble_period_s: float = 9.0


class ChaseCamera:
    """Poses that keep ``targets[index]`` of a world roughly in view."""

    def __init__(
        self, world: World, config: ChaseConfig | None = None, *, index: int = 0, seed: int = 0
    ) -> None:
        self.world = world
        self.config = config or ChaseConfig()
        self.index = index
        pitch = math.radians(max(5.0, world.scenario.camera.pitch_down_deg))
        self._distance = (
            self.config.distance_m
            if self.config.distance_m is not None
            else self.config.altitude_m / math.tan(pitch)
        )
        rng = np.random.default_rng([seed, 11])
        self._phases = rng.uniform(0, 2 * math.pi, size=3)
        p0 = world.target_state(0.0, index).position_ned_m[:2]
        v = world.scenario.vehicle
        d0 = p0 - np.array([v.start_north_m, v.start_east_m])
        norm = float(np.hypot(*d0))
        self._fallback = d0 / norm if norm > 1e-6 else np.array([1.0, 0.0])

    def _direction(self, t_s: float) -> np.ndarray:
        window = np.linspace(t_s - self.config.smoothing_s, t_s, 12)
        vel = np.mean(
            [self.world.target_state(float(t), self.index).velocity_ned_m_s[:2] for t in window],
            axis=0,
        )
        d = vel + 0.3 * self._fallback
        n = float(np.hypot(*d))
        return d / n if n > 1e-9 else self._fallback

    def pose(self, t_s: float) -> Pose:
        """The chase pose at ``t_s``."""
        c = self.config
        target = self.world.target_state(t_s, self.index).position_ned_m[:2]
        w = 2 * math.pi * t_s / c.wobble_period_s
        dist = self._distance * (1.0 + c.range_wobble * math.sin(0.7 * w + self._phases[0]))
        pos = target - dist * self._direction(t_s)
        look = target - pos
        yaw = math.atan2(look[1], look[0])
        yaw += math.radians(c.yaw_wobble_deg) * math.sin(w + self._phases[1])
        return Pose(float(pos[0]), float(pos[1]), -c.altitude_m, yaw_rad=yaw)

    def velocity_ned_m_s(self, t_s: float, dt_s: float = 0.05) -> np.ndarray:
        """The chase camera's velocity at ``t_s`` (central difference)."""
        a, b = self.pose(t_s - dt_s), self.pose(t_s + dt_s)
        return (b.position_ned_m - a.position_ned_m) / (2 * dt_s)

    def yaw_rate_rad_s(self, t_s: float, dt_s: float = 0.05) -> float:
        """The chase camera's yaw rate at ``t_s`` (central difference)."""
        a, b = self.pose(t_s - dt_s), self.pose(t_s + dt_s)
        d = (b.yaw_rad - a.yaw_rad + math.pi) % (2 * math.pi) - math.pi
        return d / (2 * dt_s)
