"""Illumination over time and the camera's auto-exposure response to it.

The scene illumination swings slowly and dips when clouds pass; the auto-exposure
follows it with a lag and only partly compensates, and may re-meter in sudden steps.
Both are sampled once on a time grid, so ``image_gain(t)`` is a pure function of ``t``.
"""

from __future__ import annotations

import math

import numpy as np

from sim.scenario import CameraConfig, LightingConfig

__all__ = ["Lighting"]

_DT_S = 0.05
_COMPENSATION = 0.7  # fraction (in log space) of an illumination change that AE removes


class Lighting:
    """Illumination and exposure timelines of one scenario, plus the sun direction."""

    def __init__(
        self,
        config: LightingConfig,
        camera: CameraConfig,
        duration_s: float,
        rng: np.random.Generator,
    ) -> None:
        self.config = config
        n = math.ceil((duration_s + 2.0) / _DT_S) + 1
        t = np.arange(n) * _DT_S
        phase = rng.uniform(0, 2 * math.pi)
        illum = 1.0 + config.variation * np.sin(2 * math.pi * t / config.variation_period_s + phase)
        n_clouds = rng.poisson(config.cloud_events_per_min * duration_s / 60.0)
        for _ in range(int(n_clouds)):
            tc, width = rng.uniform(0, duration_s), rng.uniform(1.5, 6.0)
            depth = config.cloud_depth * rng.uniform(0.5, 1.0)
            illum *= 1.0 - depth * np.exp(-0.5 * ((t - tc) / width) ** 2)
        # Auto-exposure: tracks illum^-compensation through a first-order lag, with jumps.
        target = illum ** (-_COMPENSATION)
        jumps = np.ones(n)
        n_jumps = rng.poisson(camera.exposure_jumps_per_min * duration_s / 60.0)
        for _ in range(int(n_jumps)):
            tj = rng.uniform(0, duration_s)
            step = math.exp(rng.uniform(-0.5, 0.5))
            jumps = np.where((t >= tj) & (t < tj + 2.0), jumps * step, jumps)
        target = target * jumps
        exposure = np.empty(n)
        exposure[0] = target[0]
        a = (
            1.0
            if camera.auto_exposure_tau_s <= 0
            else 1 - math.exp(-_DT_S / camera.auto_exposure_tau_s)
        )
        for i in range(1, n):
            exposure[i] = exposure[i - 1] + a * (target[i] - exposure[i - 1])
        self._t = t
        self._illum = illum
        self._gain = config.brightness * illum * exposure
        az, el = math.radians(config.sun_azimuth_deg), math.radians(config.sun_elevation_deg)
        self.sun_dir_ned = np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)]
        )
        """Unit vector from the scene towards the sun, NED."""

    def illumination(self, t_s: float) -> float:
        """Relative scene illumination at ``t_s`` (1 = nominal)."""
        return float(np.interp(t_s, self._t, self._illum))

    def image_gain(self, t_s: float) -> float:
        """Overall image brightness gain at ``t_s``: illumination times exposure."""
        return float(np.interp(t_s, self._t, self._gain))

    def shadow_offset_m(self, height_m: float) -> np.ndarray:
        """North/east displacement of the shadow of a point ``height_m`` above the ground."""
        s = self.sun_dir_ned
        return -s[:2] / -s[2] * height_m
