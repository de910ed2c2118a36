"""The world: targets and distractors on their paths, static occluders, lighting.

Everything is drawn from the scenario seed when the world is built; afterwards every
query is a pure function of time. Targets move on the ground plane (down = 0); their
height is their 3-D extent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.lighting import Lighting
from sim.looks import TargetLook, make_look, vary_look
from sim.motion import SampledPath, sample_motion
from sim.scenario import OccluderConfig, Scenario

__all__ = ["Crown", "Mover", "Occluder", "Prism", "TargetState", "World"]

_STREAM_TARGET, _STREAM_DISTRACTOR, _STREAM_OCCLUDER, _STREAM_LIGHT = 1, 2, 3, 4


@dataclass(frozen=True)
class TargetState:
    """A target's state at one instant (NED metres, m/s, radians)."""

    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    heading_rad: float
    speed_m_s: float
    distance_m: float  # path length walked so far (drives the gait)


@dataclass(frozen=True)
class Prism:
    """A convex prism in the world: footprint (k, 2) north/east, heights ``z0..z1`` up."""

    footprint_ne_m: np.ndarray
    z0_m: float
    z1_m: float
    colour_bgr: tuple[float, float, float]

    def vertices_ned(self) -> np.ndarray:
        """The (2k, 3) corners: the bottom ring, then the top ring."""
        k = len(self.footprint_ne_m)
        bottom = np.column_stack([self.footprint_ne_m, np.full(k, -self.z0_m)])
        top = np.column_stack([self.footprint_ne_m, np.full(k, -self.z1_m)])
        return np.vstack([bottom, top])


@dataclass(frozen=True)
class Crown:
    """A tree crown: a sphere with leaf clusters (unit offsets and colours)."""

    centre_ned_m: np.ndarray
    radius_m: float
    colour_bgr: tuple[float, float, float]
    blob_offsets: np.ndarray  # (m, 3) unit-sphere points, scaled by the radius
    blob_colours: np.ndarray  # (m, 3) BGR


@dataclass(frozen=True)
class Occluder:
    """A static object: prisms and crowns, with its height span for draw layering."""

    kind: str
    prisms: tuple[Prism, ...]
    crowns: tuple[Crown, ...]
    bottom_m: float  # lowest height of the part that hangs over targets
    top_m: float
    centre_ned_m: np.ndarray


@dataclass(frozen=True)
class Mover:
    """A target or a distractor: its path and its look."""

    role: str  # "target" or "distractor"
    index: int
    path: SampledPath
    look: TargetLook


def _rotated_rect(centre: np.ndarray, length: float, width: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    fwd, right = np.array([c, s]), np.array([-s, c])
    corners = [(1, -1), (1, 1), (-1, 1), (-1, -1)]
    return np.array([centre + 0.5 * (a * length * fwd + b * width * right) for a, b in corners])


def _polygon_circle(centre: np.ndarray, radius: float, k: int = 8) -> np.ndarray:
    a = np.arange(k) * 2 * math.pi / k
    return centre + radius * np.column_stack([np.cos(a), np.sin(a)])


def _build_occluder(cfg: OccluderConfig, rng: np.random.Generator) -> Occluder:
    c = np.asarray(cfg.centre_ne_m, dtype=float)
    yaw = math.radians(cfg.yaw_deg)
    length, width = cfg.size_m
    h = cfg.height_m
    if cfg.kind == "tree":
        r = 0.5 * length
        centre_h = max(h - r, r * 0.6)
        green = np.array((40, 110, 60)) * rng.uniform(0.7, 1.2, size=3)
        trunk = Prism(_polygon_circle(c, max(0.12, 0.06 * r), 6), 0.0, centre_h, (40.0, 60.0, 80.0))
        m = 14
        v = rng.normal(size=(m, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:, 2] = -np.abs(v[:, 2])  # clusters on the upper half, seen from above
        shades = np.clip(green * rng.uniform(0.6, 1.4, size=(m, 1)), 0, 255)
        crown = Crown(
            np.array([c[0], c[1], -centre_h]),
            r,
            (float(green[0]), float(green[1]), float(green[2])),
            v * 0.6,
            shades,
        )
        return Occluder(
            "tree", (trunk,), (crown,), centre_h - r, h, np.array([c[0], c[1], -centre_h])
        )
    if cfg.kind == "roof":
        tiles = tuple(float(x) for x in np.array((50, 60, 150)) * rng.uniform(0.8, 1.2, size=3))
        slab = Prism(_rotated_rect(c, length, width, yaw), h - 0.3, h, tiles)  # type: ignore[arg-type]
        posts = tuple(
            Prism(_rotated_rect(p, 0.2, 0.2, yaw), 0.0, h - 0.3, (90.0, 90.0, 95.0))
            for p in _rotated_rect(c, length * 0.9, width * 0.9, yaw)
        )
        return Occluder("roof", (slab, *posts), (), h - 0.3, h, np.array([c[0], c[1], -h]))
    if cfg.kind == "bridge":
        grey = float(rng.uniform(110, 150))
        deck = Prism(_rotated_rect(c, length, width, yaw), h - 1.0, h, (grey, grey, grey * 1.03))
        off = 0.5 * width - 0.15
        fwd = np.array([math.cos(yaw), math.sin(yaw)])
        right = np.array([-fwd[1], fwd[0]])
        rails = tuple(
            Prism(
                _rotated_rect(c + side * off * right, length, 0.3, yaw),
                h,
                h + 1.0,
                (grey * 0.8, grey * 0.8, grey * 0.8),
            )
            for side in (-1, 1)
        )
        pillars = tuple(
            Prism(
                _rotated_rect(c + a * 0.45 * length * fwd, 1.0, width * 0.6, yaw),
                0.0,
                h - 1.0,
                (grey * 0.7, grey * 0.7, grey * 0.7),
            )
            for a in (-1, 1)
        )
        return Occluder(
            "bridge", (deck, *rails, *pillars), (), h - 1.0, h + 1.0, np.array([c[0], c[1], -h])
        )
    wall = tuple(float(x) for x in np.array((150, 160, 170)) * rng.uniform(0.7, 1.1, size=3))
    box = Prism(_rotated_rect(c, length, width, yaw), 0.0, h, wall)  # type: ignore[arg-type]
    return Occluder("building", (box,), (), 0.0, h, np.array([c[0], c[1], -h / 2]))


class World:
    """Targets, distractors, occluders and lighting of a scenario, fixed by its seed."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        seed = scenario.seed
        self.targets: list[Mover] = []
        for i, t in enumerate(scenario.targets):
            rng = np.random.default_rng([seed, _STREAM_TARGET, i])
            path = sample_motion(t.motion, scenario.duration_s, rng)
            look = make_look(t.kind, rng, t.size_m, t.colour_bgr)
            self.targets.append(Mover("target", i, path, look))
        self.distractors: list[Mover] = []
        for i, d in enumerate(scenario.distractors):
            rng = np.random.default_rng([seed, _STREAM_DISTRACTOR, i])
            path = sample_motion(d.motion, scenario.duration_s, rng)
            if d.look_like is not None and scenario.targets[d.look_like].kind == d.kind:
                look = vary_look(self.targets[d.look_like].look, rng, d.look_variation)
            else:
                look = make_look(d.kind, rng, d.size_m, d.colour_bgr)
            self.distractors.append(Mover("distractor", i, path, look))
        self.occluders = [
            _build_occluder(o, np.random.default_rng([seed, _STREAM_OCCLUDER, i]))
            for i, o in enumerate(scenario.occluders)
        ]
        self.lighting = Lighting(
            scenario.lighting,
            scenario.camera,
            scenario.duration_s,
            np.random.default_rng([seed, _STREAM_LIGHT]),
        )

    @property
    def movers(self) -> list[Mover]:
        """Targets first, then distractors."""
        return [*self.targets, *self.distractors]

    @staticmethod
    def state_of(mover: Mover, t_s: float) -> TargetState:
        """A mover's state at ``t_s``."""
        ne, vel, heading, dist = mover.path.at(t_s)
        return TargetState(
            position_ned_m=np.array([ne[0], ne[1], 0.0]),
            velocity_ned_m_s=np.array([vel[0], vel[1], 0.0]),
            heading_rad=heading,
            speed_m_s=float(math.hypot(vel[0], vel[1])),
            distance_m=dist,
        )

    def target_state(self, t_s: float, index: int = 0) -> TargetState:
        """State of ``targets[index]`` at ``t_s``: a pure function of ``t_s``."""
        return self.state_of(self.targets[index], t_s)

    def distractor_state(self, t_s: float, index: int = 0) -> TargetState:
        """State of ``distractors[index]`` at ``t_s``."""
        return self.state_of(self.distractors[index], t_s)

    @staticmethod
    def _local_to_ne(state: TargetState, xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
        rot = np.array([[c, -s], [s, c]])
        return xy @ rot.T + state.position_ned_m[:2]

    def box_corners_ned(self, mover: Mover, t_s: float) -> np.ndarray:
        """The 8 corners (NED) of the mover's oriented 3-D box at ``t_s``."""
        state = self.state_of(mover, t_s)
        length, width, height = mover.look.size_m
        rect = np.array(
            [
                [0.5 * length, -0.5 * width],
                [0.5 * length, 0.5 * width],
                [-0.5 * length, 0.5 * width],
                [-0.5 * length, -0.5 * width],
            ]
        )
        ne = self._local_to_ne(state, rect)
        return np.vstack(
            [np.column_stack([ne, np.zeros(4)]), np.column_stack([ne, np.full(4, -height)])]
        )

    def target_box_corners_ned(self, t_s: float, index: int = 0) -> np.ndarray:
        """The 8 corners (NED) of ``targets[index]``'s 3-D box at ``t_s``."""
        return self.box_corners_ned(self.targets[index], t_s)

    def prisms_of(self, mover: Mover, t_s: float) -> list[Prism]:
        """The mover's parts placed in the world at ``t_s`` (with the gait applied)."""
        state = self.state_of(mover, t_s)
        look = mover.look
        phase = 2 * math.pi * state.distance_m / look.stride_m if look.stride_m > 0 else 0.0
        moving = min(1.0, state.speed_m_s / 0.3)
        out = []
        for part in look.parts:
            xy = part.footprint_m
            if part.swing_m:
                xy = xy + np.array(
                    [part.swing_m * moving * math.sin(phase + part.swing_phase_rad), 0.0]
                )
            out.append(Prism(self._local_to_ne(state, xy), part.z0_m, part.z1_m, part.colour_bgr))
        return out
