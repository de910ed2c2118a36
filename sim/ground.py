"""The procedural ground: one periodic texture map, built once per world, with a pyramid.

The map covers ``world.size_m`` square and repeats beyond it (the renderer samples it
with wrap-around), so the ground never ends. Surfaces: grass, crop fields in parcels
with rows, asphalt, sand with ripples, water with waves, plus configured roads (with
a dashed centre line) and water polygons. Detail comes at several scales: noise octaves
from tens of metres down to one texel, and, when scikit-image is importable, its
packaged sample photographs (grass, gravel) as fine detail. Nothing is downloaded.

Texel ``(col, row)`` holds the ground at ``east = e0 + (col + 0.5) * texel_m`` and
``north = n0 + (row + 0.5) * texel_m``; level ``L`` of the pyramid halves that ``L`` times.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sim.scenario import WorldConfig

__all__ = ["GroundMap", "build_ground", "ground_for"]

_MIN_LEVEL_PX = 32


@dataclass(frozen=True)
class GroundMap:
    """A periodic ground texture pyramid and its placement in the world."""

    levels: tuple[np.ndarray, ...]  # BGR uint8, level 0 first
    texel_m: float  # level-0 texel size
    origin_ne_m: tuple[float, float]  # (n0, e0): the map's south-west... first texel corner
    mean_bgr: tuple[float, float, float]

    @property
    def size_px(self) -> int:
        """Side of level 0 in texels."""
        return int(self.levels[0].shape[0])

    def ne_to_texel(self, level: int) -> np.ndarray:
        """3x3 affine map from homogeneous (north, east, 1) to level-``level`` (col, row, 1)."""
        scale = 2.0**level
        t = self.texel_m * scale
        n0, e0 = self.origin_ne_m
        # level-0 pixel-centre coordinate x0 = (e - e0)/texel - 0.5; xL = (x0 + 0.5)/2^L - 0.5
        return np.array(
            [[0.0, 1.0 / t, -e0 / t - 0.5], [1.0 / t, 0.0, -n0 / t - 0.5], [0.0, 0.0, 1.0]]
        )


def _periodic_noise(n: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Smooth periodic noise (n, n) float32 in about [-1, 1] with ``cells`` features across."""
    cells = max(1, min(cells, n))
    while n % cells:
        cells -= 1
    g = rng.standard_normal((cells, cells)).astype(np.float32)
    if cells >= n:
        return g
    cell_px = n // cells
    padded = np.pad(g, 2, mode="wrap")
    big = cv2.resize(padded, ((cells + 4) * cell_px,) * 2, interpolation=cv2.INTER_CUBIC)
    return np.ascontiguousarray(big[2 * cell_px : 2 * cell_px + n, 2 * cell_px : 2 * cell_px + n])


def _fbm(n: int, size_m: float, scales_m: list[float], rng: np.random.Generator) -> np.ndarray:
    """Sum of noise octaves with feature sizes ``scales_m`` (weights fall with the scale)."""
    out = np.zeros((n, n), np.float32)
    total = 0.0
    for s in scales_m:
        w = (s / scales_m[0]) ** 0.6
        out += w * _periodic_noise(n, max(1, round(size_m / s)), rng)
        total += w
    return out / total


def _photo(name: str) -> np.ndarray | None:
    """A packaged scikit-image sample photo (grey, float32 around 0), or None."""
    try:
        import skimage.data
    except ImportError:
        return None
    path = Path(skimage.data.__file__).parent / name
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        return None
    f = img.astype(np.float32) / 255.0
    return f - float(f.mean())


def _tile_photo(photo: np.ndarray, n: int, tile_px: int) -> np.ndarray:
    """Mirror-tile ``photo`` at ``tile_px`` texels per copy over an (n, n) periodic map."""
    tile_px = max(4, tile_px)
    while n % (2 * tile_px):
        tile_px -= 1
    t = cv2.resize(photo, (tile_px, tile_px), interpolation=cv2.INTER_AREA)
    block = np.vstack([np.hstack([t, t[:, ::-1]]), np.hstack([t[::-1], t[::-1, ::-1]])])
    reps = n // (2 * tile_px)
    return np.tile(block, (reps, reps))


def _colourise(value: np.ndarray, dark: tuple, light: tuple) -> np.ndarray:
    """Blend two BGR colours by ``value`` in [0, 1] -> (n, n, 3) float32."""
    v = np.clip(value, 0.0, 1.0)[..., None]
    return (np.asarray(dark, np.float32) * (1 - v) + np.asarray(light, np.float32) * v).astype(
        np.float32
    )


def _needed(cfg: WorldConfig) -> set[str]:
    need: set[str] = {"grass", "field", "sand"} if cfg.ground == "mixed" else {str(cfg.ground)}
    if cfg.roads:
        need.add("asphalt")
    if cfg.water:
        need |= {"water", "sand"}
    return need


def _surfaces(cfg: WorldConfig, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The surface textures this world uses, each (n, n, 3) float32 BGR."""
    size, texel = cfg.size_m, cfg.size_m / n
    need = _needed(cfg)
    fine = _fbm(n, size, [8.0, 2.0, 0.5], rng)
    grain = _periodic_noise(n, n // 2, rng) * 0.5 + _periodic_noise(n, n, rng) * 0.5
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    out: dict[str, np.ndarray] = {}
    grass_photo = _photo("grass.png") if cfg.photo_textures else None
    gravel_photo = _photo("gravel.png") if cfg.photo_textures else None

    if "grass" in need:
        _grass(out, n, size, texel, fine, grain, grass_photo, rng)
    if "field" in need:
        _field(out, n, size, texel, fine, xx, yy, rng)
    if "asphalt" in need:
        a = 0.45 + 0.2 * fine + 0.25 * grain
        asphalt = _colourise(a, (70, 70, 72), (125, 125, 128))
        if gravel_photo is not None:
            asphalt *= (1.0 + 0.5 * _tile_photo(gravel_photo, n, round(1.5 / texel)))[..., None]
        out["asphalt"] = asphalt
    if "sand" in need or "water" in need:
        warp = _fbm(n, size, [12.0, 4.0], rng) * 6.0
        ripple = 0.5 + 0.5 * np.sin(
            2 * math.pi * (xx * texel * 0.8 + yy * texel * 0.3 + warp) / 1.2
        )
        s = 0.55 + 0.15 * ripple + 0.2 * fine + 0.1 * grain
        out["sand"] = _colourise(s, (110, 160, 190), (170, 210, 235))
        if "water" in need:
            waves = 0.5 + 0.25 * np.sin(2 * math.pi * (xx * texel + 0.5 * warp) / 2.0) + 0.25 * fine
            water = _colourise(waves, (70, 55, 25), (130, 110, 60))
            glint = (_periodic_noise(n, n // 3, rng) > 2.2).astype(np.float32)
            out["water"] = water + glint[..., None] * 90.0
    return out


def _grass(
    out: dict,
    n: int,
    size: float,
    texel: float,
    fine: np.ndarray,
    grain: np.ndarray,
    grass_photo: np.ndarray | None,
    rng: np.random.Generator,
) -> None:
    g = 0.5 + 0.35 * _fbm(n, size, [30.0, 10.0, 3.0], rng) + 0.15 * grain
    grass = _colourise(g, (35, 85, 55), (75, 160, 120))
    if grass_photo is not None:
        grass *= (1.0 + 0.6 * _tile_photo(grass_photo, n, round(3.0 / texel)))[..., None]
    out["grass"] = grass


def _field(
    out: dict,
    n: int,
    size: float,
    texel: float,
    fine: np.ndarray,
    xx: np.ndarray,
    yy: np.ndarray,
    rng: np.random.Generator,
) -> None:
    # Crop fields: Voronoi parcels (periodic), each with rows at its own angle and crop.
    parcel_id = _parcels(n, size, rng)
    k = int(parcel_id.max()) + 1
    angle = rng.uniform(0, np.pi, size=k)
    spacing = rng.uniform(0.5, 1.2, size=k)
    # Whole numbers of rows across the tile keep the pattern periodic (no seam at the edge).
    waves_x = np.round(size * np.cos(angle) / spacing).astype(np.float32)[parcel_id]
    waves_y = np.round(size * np.sin(angle) / spacing).astype(np.float32)[parcel_id]
    rows = 0.5 + 0.5 * np.sin(2 * math.pi * (waves_x * xx + waves_y * yy) / n)
    crops = np.array(
        [(60, 150, 110), (80, 170, 200), (55, 80, 115), (50, 120, 80), (90, 150, 170)], np.float32
    )
    crop = crops[rng.integers(0, len(crops), size=int(parcel_id.max()) + 1)][parcel_id]
    field = crop * (0.8 + 0.25 * rows + 0.15 * fine)[..., None]
    out["field"] = field


def _parcels(n: int, size_m: float, rng: np.random.Generator) -> np.ndarray:
    """Periodic Voronoi parcel ids (n, n) int32, parcels of about 30 m, by a distance
    transform over the tile with a wrapped margin of seeds around it."""
    k = max(4, round((size_m / 30.0) ** 2))
    seeds = rng.uniform(0, 1, size=(k, 2))
    margin = n // 4 if n >= 1024 else n
    side = n + 2 * margin
    src = np.ones((side, side), np.uint8)
    placed: list[tuple[int, int, int]] = []
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            for i, (sy, sx) in enumerate(seeds):
                y = int(sy * n) + dy * n + margin
                x = int(sx * n) + dx * n + margin
                if 0 <= y < side and 0 <= x < side:
                    src[y, x] = 0
                    placed.append((y, x, i))
    _, raw = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    labels = np.asarray(raw, dtype=np.intp)
    lut = np.zeros(int(labels.max()) + 1, np.int32)
    for y, x, i in placed:
        lut[labels[y, x]] = i
    return lut[labels[margin : margin + n, margin : margin + n]]


def _ne_to_px(points_ne: np.ndarray, cfg: WorldConfig, texel: float) -> np.ndarray:
    n0 = cfg.centre_ne_m[0] - cfg.size_m / 2
    e0 = cfg.centre_ne_m[1] - cfg.size_m / 2
    p = np.asarray(points_ne, dtype=float)
    return np.column_stack([(p[:, 1] - e0) / texel, (p[:, 0] - n0) / texel])


def _periodic_offsets(n: int) -> list[np.ndarray]:
    return [np.array([dx * n, dy * n]) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]


def _draw_features(img: np.ndarray, cfg: WorldConfig, surfaces: dict[str, np.ndarray]) -> None:
    n = img.shape[0]
    texel = cfg.size_m / n
    shift = 4
    scale = float(1 << shift)
    for water in cfg.water:
        px = _ne_to_px(np.asarray(water.polygon_ne_m), cfg, texel)
        mask = np.zeros((n, n), np.uint8)
        shore = np.zeros((n, n), np.uint8)
        for off in _periodic_offsets(n):
            pts = ((px + off) * scale).astype(np.int32)
            cv2.fillPoly(mask, [pts], 255, cv2.LINE_AA, shift)
            cv2.polylines(shore, [pts], True, 255, max(2, round(1.5 / texel)), cv2.LINE_AA, shift)
        soft = cv2.GaussianBlur(shore, (0, 0), 0.5 / texel).astype(np.float32)[..., None] / 255
        img[:] = img * (1 - soft) + surfaces["sand"] * soft
        m = mask.astype(np.float32)[..., None] / 255
        img[:] = img * (1 - m) + surfaces["water"] * m
    for road in cfg.roads:
        px = _ne_to_px(np.asarray(road.points_ne_m), cfg, texel)
        width_px = max(1, round(road.width_m / texel))
        mask = np.zeros((n, n), np.uint8)
        edge = np.zeros((n, n), np.uint8)
        for off in _periodic_offsets(n):
            pts = ((px + off) * scale).astype(np.int32)
            cv2.polylines(
                edge, [pts], False, 255, width_px + max(2, round(0.6 / texel)), cv2.LINE_AA, shift
            )
            cv2.polylines(mask, [pts], False, 255, width_px, cv2.LINE_AA, shift)
        e = (edge.astype(np.float32) - mask.astype(np.float32)).clip(0)[..., None] / 255
        img[:] = img * (1 - 0.5 * e) + np.float32(60) * 0.5 * e
        m = mask.astype(np.float32)[..., None] / 255
        img[:] = img * (1 - m) + surfaces["asphalt"] * m
        if road.lane_markings:
            _dashes(img, px, texel, n)


def _dashes(img: np.ndarray, px: np.ndarray, texel: float, n: int) -> None:
    dash, gap = 3.0 / texel, 6.0 / texel
    thick = max(1, round(0.15 / texel))
    for a, b in itertools.pairwise(px):
        seg = b - a
        length = float(np.hypot(*seg))
        if length < 1e-6:
            continue
        d = seg / length
        s = 0.0
        while s < length:
            p0, p1 = a + d * s, a + d * min(s + dash, length)
            for off in _periodic_offsets(n):
                q0 = tuple(int(v) for v in np.round((p0 + off) * 16))
                q1 = tuple(int(v) for v in np.round((p1 + off) * 16))
                cv2.line(img, q0, q1, (225, 230, 235), thick, cv2.LINE_AA, 4)
            s += dash + gap


def _pyr_down_periodic(img: np.ndarray) -> np.ndarray:
    pad = 4
    padded = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_WRAP)
    small = cv2.pyrDown(padded)
    h = img.shape[0] // 2
    return np.ascontiguousarray(small[pad // 2 : pad // 2 + h, pad // 2 : pad // 2 + h])


def build_ground(cfg: WorldConfig, seed: int) -> GroundMap:
    """Build the ground map of a world config (deterministic from ``seed``)."""
    rng = np.random.default_rng([seed, 7])
    n = max(64, round(cfg.size_m / cfg.texel_m / 64) * 64)
    texel = cfg.size_m / n
    surfaces = _surfaces(cfg, n, rng)
    if cfg.ground == "mixed":
        region = _fbm(n, cfg.size_m, [60.0, 25.0], rng) + 0.15 * _periodic_noise(
            n, max(1, round(cfg.size_m / 5.0)), rng
        )
        img = surfaces["grass"].copy()
        for name, lo in (("field", 0.25), ("sand", -0.45)):
            w = (
                np.clip((region - lo) / 0.08, 0, 1)
                if lo > 0
                else np.clip((lo - region) / 0.08, 0, 1)
            )
            img = img * (1 - w[..., None]) + surfaces[name] * w[..., None]
    else:
        img = surfaces[cfg.ground].copy()
    _draw_features(img, cfg, surfaces)
    level0 = np.clip(img, 0, 255).astype(np.uint8)
    levels = [level0]
    while levels[-1].shape[0] // 2 >= _MIN_LEVEL_PX and levels[-1].shape[0] % 2 == 0:
        levels.append(_pyr_down_periodic(levels[-1]))
    mean = level0.reshape(-1, 3).mean(axis=0)
    n0 = cfg.centre_ne_m[0] - cfg.size_m / 2
    e0 = cfg.centre_ne_m[1] - cfg.size_m / 2
    return GroundMap(
        levels=tuple(levels),
        texel_m=texel,
        origin_ne_m=(n0, e0),
        mean_bgr=(float(mean[0]), float(mean[1]), float(mean[2])),
    )


_CACHE: dict[tuple[int, str], GroundMap] = {}


def ground_for(cfg: WorldConfig, seed: int) -> GroundMap:
    """The ground map for ``(cfg, seed)``, built once per process and reused.

    ``cfg.ground_seed``, when set, replaces ``seed``.
    """
    if cfg.ground_seed is not None:
        seed = cfg.ground_seed
    key = (seed, cfg.model_dump_json())
    if key not in _CACHE:
        if len(_CACHE) >= 2:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = build_ground(cfg, seed)
    return _CACHE[key]
