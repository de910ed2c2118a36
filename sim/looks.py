"""How targets look: convex parts (prisms) inside each target's 3-D box, with colours.

A target's local frame is x forward, y right, z up from the ground, centred on the
target's position. Every part lies inside the box ``|x| <= L/2, |y| <= W/2, 0 <= z <= H``,
so the drawn silhouette never leaves the projection of the 3-D box (the ground truth).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = ["DEFAULT_SIZE_M", "Part", "TargetLook", "make_look", "vary_look"]

DEFAULT_SIZE_M: dict[str, tuple[float, float, float]] = {
    "person": (0.45, 0.55, 1.75),
    "car": (4.4, 1.8, 1.5),
    "cyclist": (1.75, 0.6, 1.75),
    "boat": (5.0, 2.0, 1.6),
}
"""Length, width, height of each kind's 3-D box, metres."""

_CLOTHES = np.array(
    [
        (40, 40, 200),
        (200, 60, 30),
        (30, 160, 30),
        (30, 200, 230),
        (230, 230, 230),
        (40, 40, 40),
        (160, 90, 140),
        (20, 110, 230),
        (130, 130, 130),
        (200, 170, 60),
    ],
    dtype=float,
)
_SKIN = np.array([(90, 120, 170), (60, 90, 140), (120, 160, 210), (50, 70, 100)], dtype=float)
_PAINT = np.array(
    [
        (235, 235, 235),
        (30, 30, 30),
        (40, 40, 180),
        (160, 80, 20),
        (150, 150, 150),
        (40, 120, 40),
        (30, 170, 220),
        (90, 60, 40),
    ],
    dtype=float,
)


@dataclass(frozen=True)
class Part:
    """A convex prism: footprint (k, 2) forward/right metres, heights ``z0_m..z1_m`` up.

    ``swing_m`` moves the part forward and back with the gait phase (legs, pedals);
    ``swing_phase_rad`` offsets that motion (the other leg).
    """

    footprint_m: np.ndarray
    z0_m: float
    z1_m: float
    colour_bgr: tuple[float, float, float]
    swing_m: float = 0.0
    swing_phase_rad: float = 0.0


@dataclass(frozen=True)
class TargetLook:
    """The kind, the 3-D box size and the parts of one target."""

    kind: str
    size_m: tuple[float, float, float]
    parts: tuple[Part, ...]
    stride_m: float  # path length of one gait cycle (0: no gait)


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x1, y0], [x1, y1], [x0, y1], [x0, y0]], dtype=float)


def _chamfer(half_l: float, half_w: float, cut: float) -> np.ndarray:
    c = min(cut, half_l * 0.4, half_w * 0.4)
    return np.array(
        [
            [half_l, -half_w + c],
            [half_l, half_w - c],
            [half_l - c, half_w],
            [-half_l + c, half_w],
            [-half_l, half_w - c],
            [-half_l, -half_w + c],
            [-half_l + c, -half_w],
            [half_l - c, -half_w],
        ],
        dtype=float,
    )


def _tuple(c: np.ndarray) -> tuple[float, float, float]:
    c = np.clip(c, 0.0, 255.0)
    return float(c[0]), float(c[1]), float(c[2])


def _person(
    size: tuple[float, float, float], rng: np.random.Generator, main: np.ndarray
) -> tuple[tuple[Part, ...], float]:
    ln, w, h = size
    trousers = _CLOTHES[rng.integers(len(_CLOTHES))]
    skin = _SKIN[rng.integers(len(_SKIN))]
    hair = np.array((30, 40, 60)) * rng.uniform(0.6, 1.6)
    leg_h, torso_top = 0.49 * h, 0.83 * h
    leg_l, leg_w = 0.36 * ln, 0.28 * w
    swing = 0.5 * ln - 0.5 * leg_l
    parts = [
        Part(
            _rect(-leg_l / 2, leg_l / 2, -0.42 * w, -0.42 * w + leg_w),
            0.0,
            leg_h,
            _tuple(trousers),
            swing,
            0.0,
        ),
        Part(
            _rect(-leg_l / 2, leg_l / 2, 0.42 * w - leg_w, 0.42 * w),
            0.0,
            leg_h,
            _tuple(trousers),
            swing,
            np.pi,
        ),
        Part(_rect(-0.3 * ln, 0.3 * ln, -0.5 * w, 0.5 * w), leg_h, torso_top, _tuple(main)),
        Part(_rect(-0.25 * ln, 0.25 * ln, -0.2 * w, 0.2 * w), torso_top, 0.87 * h, _tuple(skin)),
        Part(_rect(-0.28 * ln, 0.28 * ln, -0.2 * w, 0.2 * w), 0.87 * h, 0.96 * h, _tuple(skin)),
        Part(_rect(-0.3 * ln, 0.26 * ln, -0.21 * w, 0.21 * w), 0.96 * h, h, _tuple(hair)),
    ]
    return tuple(parts), 1.4


def _car(
    size: tuple[float, float, float], rng: np.random.Generator, main: np.ndarray
) -> tuple[tuple[Part, ...], float]:
    ln, w, h = size
    tyre = (25.0, 25.0, 28.0)
    glass = _tuple(np.array((70, 55, 45)) * rng.uniform(0.7, 1.3))
    wl, ww = 0.16 * ln, 0.12 * w
    parts = [
        Part(
            _rect(0.3 * ln - wl / 2, 0.3 * ln + wl / 2, -0.5 * w, -0.5 * w + ww),
            0.0,
            0.42 * h,
            tyre,
        ),
        Part(
            _rect(0.3 * ln - wl / 2, 0.3 * ln + wl / 2, 0.5 * w - ww, 0.5 * w), 0.0, 0.42 * h, tyre
        ),
        Part(
            _rect(-0.32 * ln - wl / 2, -0.32 * ln + wl / 2, -0.5 * w, -0.5 * w + ww),
            0.0,
            0.42 * h,
            tyre,
        ),
        Part(
            _rect(-0.32 * ln - wl / 2, -0.32 * ln + wl / 2, 0.5 * w - ww, 0.5 * w),
            0.0,
            0.42 * h,
            tyre,
        ),
        Part(_chamfer(0.5 * ln, 0.49 * w, 0.3), 0.17 * h, 0.6 * h, _tuple(main)),
        Part(
            _chamfer(0.26 * ln, 0.45 * w, 0.25) + np.array([-0.06 * ln, 0.0]),
            0.6 * h,
            0.95 * h,
            glass,
        ),
        Part(
            _chamfer(0.2 * ln, 0.42 * w, 0.2) + np.array([-0.08 * ln, 0.0]),
            0.95 * h,
            h,
            _tuple(main * 0.95),
        ),
    ]
    return tuple(parts), 0.0


def _cyclist(
    size: tuple[float, float, float], rng: np.random.Generator, main: np.ndarray
) -> tuple[tuple[Part, ...], float]:
    ln, w, h = size
    metal = _PAINT[rng.integers(len(_PAINT))] * 0.8
    tyre = (25.0, 25.0, 25.0)
    skin = _SKIN[rng.integers(len(_SKIN))]
    helmet = _CLOTHES[rng.integers(len(_CLOTHES))]
    wr = 0.19 * ln
    parts = [
        Part(_rect(0.5 * ln - 2 * wr, 0.5 * ln, -0.04 * w, 0.04 * w), 0.0, 0.4 * h, tyre),
        Part(_rect(-0.5 * ln, -0.5 * ln + 2 * wr, -0.04 * w, 0.04 * w), 0.0, 0.4 * h, tyre),
        Part(_rect(-0.3 * ln, 0.32 * ln, -0.05 * w, 0.05 * w), 0.25 * h, 0.5 * h, _tuple(metal)),
        Part(
            _rect(-0.08 * ln, 0.08 * ln, -0.3 * w, -0.05 * w),
            0.12 * h,
            0.58 * h,
            _tuple(skin * 0.6),
            0.05 * ln,
            0.0,
        ),
        Part(
            _rect(-0.08 * ln, 0.08 * ln, 0.05 * w, 0.3 * w),
            0.12 * h,
            0.58 * h,
            _tuple(skin * 0.6),
            0.05 * ln,
            np.pi,
        ),
        Part(_rect(-0.2 * ln, 0.12 * ln, -0.35 * w, 0.35 * w), 0.55 * h, 0.86 * h, _tuple(main)),
        Part(_rect(0.05 * ln, 0.3 * ln, -0.5 * w, 0.5 * w), 0.62 * h, 0.7 * h, _tuple(main * 0.85)),
        Part(_rect(0.0, 0.16 * ln, -0.17 * w, 0.17 * w), 0.86 * h, h, _tuple(helmet)),
    ]
    return tuple(parts), 2.2


def _boat(
    size: tuple[float, float, float], rng: np.random.Generator, main: np.ndarray
) -> tuple[tuple[Part, ...], float]:
    ln, w, h = size
    hull = np.array(
        [
            [0.5 * ln, 0.0],
            [0.2 * ln, 0.5 * w],
            [-0.5 * ln, 0.45 * w],
            [-0.5 * ln, -0.45 * w],
            [0.2 * ln, -0.5 * w],
        ],
        dtype=float,
    )
    deck = np.array((220, 225, 230)) * rng.uniform(0.8, 1.0)
    parts = [
        Part(hull, 0.0, 0.45 * h, _tuple(main)),
        Part(hull * [0.94, 0.9], 0.45 * h, 0.5 * h, _tuple(deck)),
        Part(_rect(-0.25 * ln, 0.05 * ln, -0.32 * w, 0.32 * w), 0.5 * h, h, _tuple(deck * 0.9)),
        Part(_rect(0.05 * ln, 0.1 * ln, -0.3 * w, 0.3 * w), 0.5 * h, 0.85 * h, (70.0, 60.0, 50.0)),
    ]
    return tuple(parts), 0.0


_BUILDERS = {"person": _person, "car": _car, "cyclist": _cyclist, "boat": _boat}


def make_look(
    kind: str,
    rng: np.random.Generator,
    size_m: tuple[float, float, float] | None = None,
    colour_bgr: tuple[int, int, int] | None = None,
) -> TargetLook:
    """A target look drawn from ``rng``: size (±8 % unless given), colours, parts."""
    if size_m is None:
        base = np.asarray(DEFAULT_SIZE_M[kind])
        size_arr = base * rng.uniform(0.92, 1.08, size=3)
        size = (float(size_arr[0]), float(size_arr[1]), float(size_arr[2]))
    else:
        size = size_m
    palette = _PAINT if kind in ("car", "boat") else _CLOTHES
    main = (
        np.asarray(colour_bgr, dtype=float)
        if colour_bgr is not None
        else palette[rng.integers(len(palette))] * rng.uniform(0.8, 1.15)
    )
    parts, stride = _BUILDERS[kind](size, rng, main)
    return TargetLook(kind=kind, size_m=size, parts=parts, stride_m=stride)


def vary_look(look: TargetLook, rng: np.random.Generator, amount: float) -> TargetLook:
    """A look-alike: the same parts with colours jittered by ``amount`` (0..1)."""
    parts = []
    for p in look.parts:
        jitter = rng.uniform(-1.0, 1.0, size=3) * 80.0 * amount
        parts.append(replace(p, colour_bgr=_tuple(np.asarray(p.colour_bgr) + jitter)))
    scale = 1.0 + rng.uniform(-0.05, 0.05) * min(1.0, amount * 5)
    size = (look.size_m[0], look.size_m[1], look.size_m[2] * scale)
    scaled = tuple(replace(p, z0_m=p.z0_m * scale, z1_m=p.z1_m * scale) for p in parts)
    return TargetLook(kind=look.kind, size_m=size, parts=scaled, stride_m=look.stride_m)
