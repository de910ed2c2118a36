"""Drawing the scene's objects: projected convex prisms and tree crowns, with shading.

Every object is a set of convex solids. A convex solid's image is the convex hull of its
projected corners, so each visible face is one ``cv2.fillConvexPoly`` call. Objects are
drawn far to near (painter's algorithm); overhead occluders (crowns, roofs, decks) seen
from above are drawn after everything on the ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from follow.core import CameraModel, Pose
from sim.world import Crown, Prism

__all__ = ["DrawItem", "ProjectedItem", "draw_item", "project_items", "shadow_polygons"]

_SHIFT = 4
_SCALE = float(1 << _SHIFT)
_AMBIENT = 0.55
_DIFFUSE = 0.6


@dataclass
class DrawItem:
    """One object to draw this frame: its solids, depth and draw layer."""

    prisms: list[Prism]
    crowns: list[Crown] = field(default_factory=list)
    depth_m: float = 0.0
    layer: int = 0
    role: str = "occluder"  # "target", "distractor" or "occluder"
    index: int = 0


@dataclass
class ProjectedItem:
    """A draw item with its corners projected to pixels."""

    item: DrawItem
    prism_uv: list[np.ndarray]  # (2k, 2) per prism
    prism_ok: list[bool]  # all corners in front of the camera
    # centre, radius px, blob uv and the crown itself, for crowns in front of the camera
    crown_uv_r: list[tuple[np.ndarray, float, np.ndarray, Crown]]
    bbox: tuple[float, float, float, float] | None  # x0, y0, x1, y1 of all corners

    def silhouettes(self) -> list[np.ndarray]:
        """Convex pixel polygons covering the item (for visibility masks)."""
        polys: list[np.ndarray] = []
        if self.item.role != "occluder":
            pts = [uv for uv, ok in zip(self.prism_uv, self.prism_ok, strict=True) if ok]
            if pts:
                polys.append(cv2.convexHull(np.vstack(pts).astype(np.float32)).reshape(-1, 2))
        else:
            for uv, ok in zip(self.prism_uv, self.prism_ok, strict=True):
                if ok:
                    polys.append(cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2))
        for centre, r, _, _ in self.crown_uv_r:
            a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            polys.append((centre + r * np.column_stack([np.cos(a), np.sin(a)])).astype(np.float32))
        return polys


def project_items(items: list[DrawItem], camera: CameraModel, pose: Pose) -> list[ProjectedItem]:
    """Project every corner of every item in one call."""
    chunks: list[np.ndarray] = []
    for it in items:
        chunks.extend(p.vertices_ned() for p in it.prisms)
        for c in it.crowns:
            chunks.append(c.centre_ned_m[None, :])
            chunks.append(c.centre_ned_m + c.blob_offsets * c.radius_m)
    if not chunks:
        return []
    uv_all, depth_all = camera.project(np.vstack(chunks), pose)
    fx = camera.intrinsics.fx_px
    out: list[ProjectedItem] = []
    i = 0
    for it in items:
        prism_uv, prism_ok = [], []
        for p in it.prisms:
            n = 2 * len(p.footprint_ne_m)
            prism_uv.append(uv_all[i : i + n])
            prism_ok.append(bool(np.all(depth_all[i : i + n] > 0.2)))
            i += n
        crowns = []
        for c in it.crowns:
            d = depth_all[i]
            m = len(c.blob_offsets)
            if d > c.radius_m + 0.2 and np.all(depth_all[i + 1 : i + 1 + m] > 0.2):
                crowns.append((uv_all[i], fx * c.radius_m / d, uv_all[i + 1 : i + 1 + m], c))
            i += 1 + m
        pts = [uv for uv, ok in zip(prism_uv, prism_ok, strict=True) if ok]
        pts += [np.vstack([cu - r, cu + r]) for cu, r, _, _ in crowns]
        bbox = None
        if pts:
            allp = np.vstack(pts)
            x0, y0 = allp.min(axis=0)
            x1, y1 = allp.max(axis=0)
            bbox = (float(x0), float(y0), float(x1), float(y1))
        out.append(ProjectedItem(it, prism_uv, prism_ok, crowns, bbox))
    return out


def _shade(
    colour: tuple[float, float, float], normal: np.ndarray, sun: np.ndarray, gain: float
) -> tuple[float, float, float]:
    k = gain * (_AMBIENT + _DIFFUSE * max(0.0, float(normal @ sun)))
    return (min(255.0, colour[0] * k), min(255.0, colour[1] * k), min(255.0, colour[2] * k))


def _fill(
    img: np.ndarray, uv: np.ndarray, colour: tuple[float, float, float], offset: np.ndarray
) -> None:
    pts = np.round((uv - offset) * _SCALE).astype(np.int32)
    cv2.fillConvexPoly(img, pts, colour, cv2.LINE_AA, _SHIFT)


def _draw_prism(
    img: np.ndarray,
    prism: Prism,
    uv: np.ndarray,
    cam_pos: np.ndarray,
    sun: np.ndarray,
    offset: np.ndarray,
) -> None:
    fp = prism.footprint_ne_m
    k = len(fp)
    nxt = np.concatenate([fp[1:], fp[:1]])
    edge = nxt - fp
    # Signed area with north as x and east as y; outward normals flip with its sign.
    area = 0.5 * float(np.sum(fp[:, 0] * nxt[:, 1] - nxt[:, 0] * fp[:, 1]))
    sign = 1.0 if area > 0 else -1.0
    normals = sign * np.column_stack([edge[:, 1], -edge[:, 0]])
    length = np.hypot(normals[:, 0], normals[:, 1])
    mids = 0.5 * (fp + nxt)
    facing = (
        normals[:, 0] * (cam_pos[0] - mids[:, 0]) + normals[:, 1] * (cam_pos[1] - mids[:, 1])
    ) > 0  # side normals are horizontal, so the face's height does not matter
    unit = normals / np.maximum(length, 1e-12)[:, None]
    light = _AMBIENT + _DIFFUSE * np.maximum(0.0, unit @ sun[:2])
    colour = np.asarray(prism.colour_bgr)
    for i in np.nonzero(facing & (length > 1e-9))[0]:
        j = (i + 1) % k
        c = np.minimum(255.0, colour * light[i])
        _fill(img, uv[[i, j, k + j, k + i]], (float(c[0]), float(c[1]), float(c[2])), offset)
    top_visible = cam_pos[2] < -prism.z1_m
    if top_visible:
        _fill(img, uv[k:], _shade(prism.colour_bgr, np.array([0.0, 0.0, -1.0]), sun, 1.08), offset)
    elif cam_pos[2] > -prism.z0_m:
        _fill(img, uv[:k], _shade(prism.colour_bgr, np.array([0.0, 0.0, 1.0]), sun, 0.8), offset)


def _part_distance(prism: Prism, cam_pos: np.ndarray) -> float:
    c = prism.footprint_ne_m.mean(axis=0)
    dz = cam_pos[2] + 0.5 * (prism.z0_m + prism.z1_m)
    return math.sqrt((cam_pos[0] - c[0]) ** 2 + (cam_pos[1] - c[1]) ** 2 + dz * dz)


def draw_item(
    img: np.ndarray,
    proj: ProjectedItem,
    camera: CameraModel,
    pose: Pose,
    sun: np.ndarray,
    offset: np.ndarray | None = None,
) -> None:
    """Draw one projected item into ``img`` (pixel coordinates shifted by ``offset``)."""
    off = np.zeros(2) if offset is None else offset
    cam_pos = camera.camera_position_ned(pose)
    parts = [
        (_part_distance(p, cam_pos), p, uv)
        for p, uv, ok in zip(proj.item.prisms, proj.prism_uv, proj.prism_ok, strict=True)
        if ok
    ]
    parts.sort(key=lambda x: -x[0])
    for _, prism, uv in parts:
        _draw_prism(img, prism, uv, cam_pos, sun, off)
    for centre, r, blobs, crown in proj.crown_uv_r:  # crowns behind the camera are left out
        c = np.round((centre - off) * _SCALE).astype(np.int32)
        base = _shade(crown.colour_bgr, np.array([0.0, 0.0, -1.0]), sun, 0.85)
        cv2.circle(img, (int(c[0]), int(c[1])), int(r * _SCALE), base, -1, cv2.LINE_AA, _SHIFT)
        for b_uv, b_col in zip(blobs, crown.blob_colours, strict=True):
            q = np.round((b_uv - off) * _SCALE).astype(np.int32)
            col = (float(b_col[0]), float(b_col[1]), float(b_col[2]))
            cv2.circle(
                img, (int(q[0]), int(q[1])), int(0.4 * r * _SCALE), col, -1, cv2.LINE_AA, _SHIFT
            )


def shadow_polygons(
    items: list[DrawItem],
    shadow_offset: Callable[[float], np.ndarray],
    camera: CameraModel,
    pose: Pose,
) -> list[np.ndarray]:
    """Pixel polygons of the shadows the items cast on the ground."""
    rings: list[np.ndarray] = []
    for it in items:
        for p in it.prisms:
            low = p.footprint_ne_m + shadow_offset(p.z0_m)
            high = p.footprint_ne_m + shadow_offset(p.z1_m)
            rings.append(np.vstack([low, high]))
        for c in it.crowns:
            a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
            ring = c.centre_ned_m[:2] + c.radius_m * np.column_stack([np.cos(a), np.sin(a)])
            rings.append(ring + shadow_offset(-c.centre_ned_m[2]))
    if not rings:
        return []
    sizes = [len(r) for r in rings]
    pts = np.vstack(rings)
    uv, depth = camera.project(np.column_stack([pts, np.zeros(len(pts))]), pose)
    out = []
    i = 0
    for n in sizes:
        if np.all(depth[i : i + n] > 0.2):
            out.append(cv2.convexHull(uv[i : i + n].astype(np.float32)).reshape(-1, 2))
        i += n
    return out
