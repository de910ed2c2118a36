"""The simulated camera: renders the world from a vehicle pose, with ground truth.

``SimCamera.render(pose, t_s)`` is pure in ``(pose, t_s)``: the world is a pure function
of time, and the only randomness (sensor noise) is drawn from a generator seeded with
``(scenario seed, frame index)``, the frame index being ``round(t_s * fps)``. Optional
``vehicle_velocity_ned_m_s`` and ``yaw_rate_rad_s`` add the blur of the vehicle's own
motion during the exposure. All projection goes through ``follow.core.geometry.CameraModel``.

Pipeline, per frame:

1. ground: the pixel-to-ground homography (from four ``CameraModel.ground_point`` rays)
   warps the pre-built periodic ground map, in horizontal bands, each from the pyramid
   level that matches its ground footprint (no aliasing far away); sky and haze above;
2. shadows of targets and occluders;
3. targets, distractors and occluders far to near, overhead occluders last; each target
   is blurred along its own image motion during the exposure;
4. the vehicle's motion blur, illumination and exposure gain with vignetting, read noise,
   and an optional JPEG round trip.

Ground truth: the target's 3-D box (``World.box_corners_ned``) projected with
``CameraModel``; the visible box is that projection clipped to the image, shrunk to the
part not hidden by nearer objects (small masks), and ``visible_fraction`` is the visible
share of the box's projected area (outside the image counts as hidden).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from follow.core import CameraModel, CameraMount, Pose
from sim.draw import DrawItem, ProjectedItem, draw_item, project_items, shadow_polygons
from sim.ground import GroundMap, ground_for
from sim.scenario import Scenario
from sim.sensor import NoiseBank, apply_jpeg, motion_blur, vignette_gain_map
from sim.world import World

__all__ = ["GroundTruth", "RenderedFrame", "SimCamera"]

_SKY_ZENITH_BGR = np.array((205.0, 160.0, 105.0), np.float32)
_HAZE_BGR = np.array((215.0, 205.0, 195.0), np.float32)
_MASK_MAX_PX = 96
_HAZE_STEPS = 48
_SHADOW_GAIN = 0.6
_OVERHEAD_MIN_M = 2.0


@dataclass(frozen=True)
class GroundTruth:
    """What the frame shows of the followed target.

    ``box_xywh_px``: the visible box (clipped to the image, occluded parts removed), None
    when nothing is visible. ``full_box_xywh_px``: the unclipped projection of the 3-D box,
    None when part of it is behind the camera.
    """

    box_xywh_px: tuple[float, float, float, float] | None
    visible_fraction: float
    target_position_ned_m: np.ndarray
    target_velocity_ned_m_s: np.ndarray
    full_box_xywh_px: tuple[float, float, float, float] | None
    t_s: float
    frame_index: int


@dataclass(frozen=True)
class RenderedFrame:
    """A rendered image (BGR uint8) with its ground truth and per-stage timings (ms)."""

    image_bgr: np.ndarray
    truth: GroundTruth
    t_s: float
    frame_index: int
    stage_ms: dict[str, float] = field(default_factory=dict)


class SimCamera:
    """Renders a scenario's world from a vehicle pose at a time."""

    def __init__(
        self,
        scenario: Scenario,
        world: World | None = None,
        *,
        target_index: int = 0,
        effects: bool = True,
    ) -> None:
        self.scenario = scenario
        self.world = world if world is not None else World(scenario)
        self.camera: CameraModel = scenario.camera_model()
        self.fps = scenario.camera.fps
        self.target_index = target_index
        self.effects = effects
        cam = scenario.camera
        self.width_px, self.height_px = cam.width_px, cam.height_px
        self.ground: GroundMap = ground_for(scenario.world, scenario.seed)
        self._vignette, self._vignette_peak = vignette_gain_map(
            cam.width_px, cam.height_px, cam.vignetting, scenario.lighting.tint_bgr
        )
        self._noise = NoiseBank(cam.width_px, cam.height_px, cam.noise_std, scenario.seed)
        self._haze_img = np.empty((cam.height_px, cam.width_px, 3), np.uint8)
        self._haze_img[:] = _HAZE_BGR.astype(np.uint8)
        self._textures = [
            _surface_texture(m.look.kind, np.random.default_rng([scenario.seed, 21, i]))
            for i, m in enumerate(self.world.movers)
        ]
        self._static = [self._occluder_item(i) for i in range(len(self.world.occluders))]
        self._tallest_mover_m = max((m.look.size_m[2] for m in self.world.movers), default=2.0)

    # ----------------------------------------------------------------- public
    def frame_index(self, t_s: float) -> int:
        """The frame number of time ``t_s`` at the camera's frame rate."""
        return round(t_s * self.fps)

    def render(
        self,
        pose: Pose,
        t_s: float,
        *,
        vehicle_velocity_ned_m_s: np.ndarray | None = None,
        yaw_rate_rad_s: float = 0.0,
        mount: CameraMount | None = None,
    ) -> RenderedFrame:
        """Render the frame seen from ``pose`` at ``t_s``, with its ground truth.

        ``mount``: the camera pointed so (a gimbal's actual attitude) from this frame on,
        until another is given; None keeps the current one (the scenario's at first).
        """
        if mount is not None and mount != self.camera.mount:
            self.camera = dataclasses.replace(self.camera, mount=mount)
        ms: dict[str, float] = {}
        t0 = time.perf_counter()
        img = self._render_ground(pose)
        t1 = time.perf_counter()
        ms["ground"] = (t1 - t0) * 1e3
        items = self._items(pose, t_s)
        proj = project_items(items, self.camera, pose)
        order = self._draw_order(proj)
        if self.scenario.lighting.shadows:
            self._draw_shadows(img, items, pose)
        t2 = time.perf_counter()
        ms["shadows"] = (t2 - t1) * 1e3
        sun = self.world.lighting.sun_dir_ned
        exposure = self.scenario.camera.exposure_s if self.effects else 0.0
        for p in order:
            if p.bbox is None or not self._on_screen(p.bbox):
                continue
            if p.item.role != "occluder":
                self._draw_mover(img, p, pose, t_s, exposure, sun)
            else:
                draw_item(img, p, self.camera, pose, sun)
        t3 = time.perf_counter()
        ms["objects"] = (t3 - t2) * 1e3
        truth = self._truth(pose, t_s, proj, order)
        t4 = time.perf_counter()
        ms["truth"] = (t4 - t3) * 1e3
        if self.effects:
            img = self._sensor(img, pose, t_s, vehicle_velocity_ned_m_s, yaw_rate_rad_s, ms)
        ms["total"] = (time.perf_counter() - t0) * 1e3
        return RenderedFrame(img, truth, t_s, self.frame_index(t_s), ms)

    def truth(self, pose: Pose, t_s: float) -> GroundTruth:
        """The ground truth of ``render(pose, t_s)`` without drawing the image."""
        proj = project_items(self._items(pose, t_s), self.camera, pose)
        return self._truth(pose, t_s, proj, self._draw_order(proj))

    # ----------------------------------------------------------------- ground
    def _pixel_to_ground(self, pose: Pose) -> np.ndarray | None:
        w, h = self.width_px, self.height_px
        for rows in ((0.98, 0.7), (0.99, 0.9), (0.999, 0.97)):
            px = [
                (0.02 * w, rows[0] * h),
                (0.98 * w, rows[0] * h),
                (0.98 * w, rows[1] * h),
                (0.02 * w, rows[1] * h),
            ]
            pts = [self.camera.ground_point(u, v, pose) for u, v in px]
            if all(p is not None for p in pts):
                src = np.array(px, np.float32)
                dst = np.array([[p[0], p[1]] for p in pts if p is not None], np.float32)
                return cv2.getPerspectiveTransform(src, dst)
        return None

    def _render_ground(self, pose: Pose) -> np.ndarray:
        w, h = self.width_px, self.height_px
        img = np.empty((h, w, 3), np.uint8)
        g = self._pixel_to_ground(pose)
        if g is None:
            img[:] = _sky_rows(np.arange(h, dtype=np.float32) - h, h)
            return img
        # Per-row ground position and footprint at the centre column.
        v = np.arange(h + 1, dtype=np.float64)
        cx = w / 2.0
        cols = np.stack([np.full_like(v, cx), v, np.ones_like(v)])
        cols_r = np.stack([np.full_like(v, cx + 1), v, np.ones_like(v)])
        p, pr = g @ cols, g @ cols_r
        sign = 1.0 if (g @ np.array([cx, h - 1.0, 1.0]))[2] > 0 else -1.0
        wv = p[2] * sign
        valid = wv > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            ne = (p[:2] / p[2]).T
            ne_r = (pr[:2] / pr[2]).T
        cam = self.camera.camera_position_ned(pose)
        alt = max(0.05, -cam[2])
        ground_dist = np.hypot(ne[:, 0] - cam[0], ne[:, 1] - cam[1])
        slant = np.sqrt(ground_dist**2 + alt**2)
        haze_d = self.scenario.world.haze_distance_m
        far = 12.0 * haze_d
        valid &= np.isfinite(slant) & (slant < far)
        fv = np.hypot(*(ne[1:] - ne[:-1]).T)
        fh = np.hypot(*(ne_r[:-1] - ne[:-1]).T)
        foot = np.sqrt(np.abs(fv * fh))
        valid_rows = valid[:-1] & np.isfinite(foot)
        if not valid_rows.any():
            img[:] = _sky_rows(np.arange(h, dtype=np.float32) - h, h)
            return img
        v_top = int(np.argmax(valid_rows))
        nlev = len(self.ground.levels)
        with np.errstate(divide="ignore", invalid="ignore"):
            level = np.floor(np.log2(np.maximum(foot, 1e-9) / self.ground.texel_m) + 0.3)
        level = np.clip(np.nan_to_num(level, nan=nlev - 1), 0, nlev - 1).astype(int)
        level[~valid_rows] = nlev - 1
        row = v_top
        while row < h:
            lev = level[row]
            end = row + 1
            while end < h and level[end] == lev and end - row < 160:
                end += 1
            shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, float(row)], [0.0, 0.0, 1.0]])
            m = self.ground.ne_to_texel(lev) @ g @ shift
            cv2.warpPerspective(
                self.ground.levels[lev],
                m,
                (w, end - row),
                dst=img[row:end],
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_WRAP,
            )
            row = end
        # Haze towards the horizon, then the sky above it.
        alpha = 1.0 - np.exp(-slant[:h] / haze_d)
        alpha[~valid_rows] = 1.0
        self._haze(img, alpha, v_top)
        if v_top > 0:
            img[:v_top] = _sky_rows(np.arange(v_top, dtype=np.float32) - v_top, h)
        self._sky_for_tilted_horizon(img, g, sign, v_top)
        return img

    def _haze(self, img: np.ndarray, alpha: np.ndarray, v_top: int) -> None:
        """Blend rows towards the haze colour, in bands of equal quantised haze."""
        q = np.round(alpha * _HAZE_STEPS) / _HAZE_STEPS
        h = self.height_px
        row = v_top
        while row < h:
            end = row + 1
            while end < h and q[end] == q[row]:
                end += 1
            a = float(q[row])
            if a > 0.0:
                band = img[row:end]
                cv2.addWeighted(band, 1.0 - a, self._haze_img[row:end], a, 0.0, dst=band)
            row = end

    def _sky_for_tilted_horizon(
        self, img: np.ndarray, g: np.ndarray, sign: float, v_top: int
    ) -> None:
        """With a rolled (unstabilised) camera, paint sky where rows are only partly ground."""
        w, h = self.width_px, self.height_px
        a, b, c = g[2] * sign
        if abs(a) * w < 1e-6 * max(abs(b), 1e-12) * h or abs(b) < 1e-12:
            return
        # Row where w(u, v) equals its value at (cx, v_top), at each image side.
        w_thr = a * (w / 2) + b * v_top + c
        rows = [(w_thr - c - a * u) / b for u in (0.0, float(w))]
        lo, hi = max(0, int(min(rows)) - 1), min(h, math.ceil(max(rows)) + 1)
        if hi - lo < 2:
            return
        yy, xx = np.mgrid[lo:hi, 0:w].astype(np.float32)
        sky = (a * xx + b * yy + c) < w_thr
        band = img[lo:hi]
        band[sky] = _HAZE_BGR.astype(np.uint8)

    # ----------------------------------------------------------------- objects
    def _occluder_item(self, i: int) -> DrawItem:
        occ = self.world.occluders[i]
        return DrawItem(list(occ.prisms), list(occ.crowns), role="occluder", index=i)

    def _items(self, pose: Pose, t_s: float) -> list[DrawItem]:
        cam = self.camera.camera_position_ned(pose)
        items: list[DrawItem] = []
        for m in self.world.movers:
            state = self.world.state_of(m, t_s)
            centre = state.position_ned_m - np.array([0.0, 0.0, m.look.size_m[2] / 2])
            items.append(
                DrawItem(
                    self.world.prisms_of(m, t_s),
                    [],
                    float(np.linalg.norm(cam - centre)),
                    0,
                    m.role,
                    m.index,
                )
            )
        for it, occ in zip(self._static, self.world.occluders, strict=True):
            overhead = occ.bottom_m >= max(_OVERHEAD_MIN_M, self._tallest_mover_m)
            above = -cam[2] > occ.top_m
            depth = float(np.linalg.norm(cam - occ.centre_ned_m))
            if overhead and above:
                # Trunks, posts and pillars stand on the ground among the targets; the
                # crown, roof or deck hangs over them and is drawn after everything below.
                for prism in (p for p in occ.prisms if p.z0_m <= 0.0):
                    centre = np.array(
                        [*prism.footprint_ne_m.mean(axis=0), -0.5 * (prism.z0_m + prism.z1_m)]
                    )
                    d = float(np.linalg.norm(cam - centre))
                    items.append(DrawItem([prism], [], d, 0, "occluder", it.index))
                hanging = [p for p in occ.prisms if p.z0_m > 0.0]
                items.append(DrawItem(hanging, it.crowns, depth, 1, "occluder", it.index))
            else:
                items.append(DrawItem(it.prisms, it.crowns, depth, 0, "occluder", it.index))
        return items

    @staticmethod
    def _draw_order(proj: list[ProjectedItem]) -> list[ProjectedItem]:
        return sorted(proj, key=lambda p: (p.item.layer, -p.item.depth_m))

    def _on_screen(self, bbox: tuple[float, float, float, float]) -> bool:
        x0, y0, x1, y1 = bbox
        return x1 >= 0 and y1 >= 0 and x0 <= self.width_px and y0 <= self.height_px

    def _draw_shadows(self, img: np.ndarray, items: list[DrawItem], pose: Pose) -> None:
        """Darken the ground under each shadow polygon (one small ROI per polygon)."""
        polys = shadow_polygons(items, self.world.lighting.shadow_offset_m, self.camera, pose)
        w, h = self.width_px, self.height_px
        for p in polys:
            x0, y0 = np.clip(np.floor(p.min(axis=0)).astype(int), 0, [w, h])
            x1, y1 = np.clip(np.ceil(p.max(axis=0)).astype(int) + 1, 0, [w, h])
            if x1 <= x0 or y1 <= y0:
                continue
            roi = img[y0:y1, x0:x1]
            mask = np.zeros(roi.shape[:2], np.uint8)
            pts = np.round((p - [x0, y0]) * 16).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 255, cv2.LINE_8, 4)
            dark = cv2.convertScaleAbs(roi, alpha=_SHADOW_GAIN)
            cv2.copyTo(dark, mask, roi)

    def _mover_of(self, p: ProjectedItem) -> int:
        return p.item.index + (0 if p.item.role == "target" else len(self.world.targets))

    def _draw_mover(
        self,
        img: np.ndarray,
        p: ProjectedItem,
        pose: Pose,
        t_s: float,
        exposure_s: float,
        sun: np.ndarray,
    ) -> None:
        """Draw a mover with its surface texture, smeared along its own image motion
        during the exposure."""
        k = self._mover_of(p)
        mover = self.world.movers[k]
        d = np.zeros(2)
        if exposure_s > 0:
            now = self.world.state_of(mover, t_s).position_ned_m
            before = self.world.state_of(mover, t_s - exposure_s).position_ned_m
            uv, depth = self.camera.project(np.vstack([now, before]), pose)
            if np.all(depth > 0.2) and np.all(np.isfinite(uv)):
                d = uv[0] - uv[1]
        blur = math.hypot(*d) >= 1.0
        assert p.bbox is not None
        pad = math.ceil(math.hypot(*d)) + 2
        x0 = max(0, math.floor(p.bbox[0]) - pad)
        y0 = max(0, math.floor(p.bbox[1]) - pad)
        x1 = min(self.width_px, math.ceil(p.bbox[2]) + pad)
        y1 = min(self.height_px, math.ceil(p.bbox[3]) + pad)
        if x1 <= x0 or y1 <= y0:
            return
        roi = img[y0:y1, x0:x1]
        layer = roi.copy()
        off = np.array([x0, y0], float)
        draw_item(layer, p, self.camera, pose, sun, off)
        drawn = cv2.absdiff(layer, roi).max(axis=2) > 0
        if drawn.any():
            tex = cv2.resize(self._textures[k], (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR)
            textured = layer[drawn].astype(np.float32) * tex[drawn][:, None]
            layer[drawn] = np.clip(textured, 0, 255).astype(np.uint8)
        if not blur:
            roi[:] = layer
            return
        mask = np.zeros(roi.shape[:2], np.float32)
        for poly in p.silhouettes():
            pts = np.round((poly - off) * 16).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1.0, cv2.LINE_AA, 4)
        layer_b = motion_blur(layer, float(d[0]), float(d[1])).astype(np.float32)
        mask_b = motion_blur(mask, float(d[0]), float(d[1]))[..., None]
        roi[:] = (roi.astype(np.float32) * (1 - mask_b) + layer_b * mask_b).astype(np.uint8)

    # ----------------------------------------------------------------- truth
    def _truth(
        self, pose: Pose, t_s: float, proj: list[ProjectedItem], order: list[ProjectedItem]
    ) -> GroundTruth:
        idx = self.target_index
        state = self.world.target_state(t_s, idx)
        corners = self.world.target_box_corners_ned(t_s, idx)
        full = self.camera.box_corners_px(corners, pose)
        base = dict(
            target_position_ned_m=state.position_ned_m,
            target_velocity_ned_m_s=state.velocity_ned_m_s,
            full_box_xywh_px=full,
            t_s=t_s,
            frame_index=self.frame_index(t_s),
        )
        if full is None:
            return GroundTruth(box_xywh_px=None, visible_fraction=0.0, **base)  # type: ignore[arg-type]
        w, h = self.width_px, self.height_px
        uv, _ = self.camera.project(corners, pose)
        hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2)
        area = float(cv2.contourArea(hull))
        inside = full[0] >= 0 and full[1] >= 0 and full[0] + full[2] <= w and full[1] + full[3] <= h
        if area <= 1e-9:
            return GroundTruth(box_xywh_px=None, visible_fraction=0.0, **base)  # type: ignore[arg-type]
        if inside:
            clip_poly, clip_area = hull, area
            clip_box = full
        else:
            rect = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32)
            clip_area, clip_poly = cv2.intersectConvexConvex(hull, rect)
            if clip_area <= 1e-9 or clip_poly is None:
                return GroundTruth(box_xywh_px=None, visible_fraction=0.0, **base)  # type: ignore[arg-type]
            clip_poly = clip_poly.reshape(-1, 2)
            bx0, by0 = clip_poly.min(axis=0)
            bx1, by1 = clip_poly.max(axis=0)
            clip_box = (float(bx0), float(by0), float(bx1 - bx0), float(by1 - by0))
        in_frame = min(1.0, clip_area / area)
        target_pos = next(
            i for i, p in enumerate(order) if p.item.role == "target" and p.item.index == idx
        )
        cx0, cy0, cw, ch = clip_box
        blockers = [
            poly
            for p in order[target_pos + 1 :]
            if p.bbox is not None
            and p.bbox[2] >= cx0
            and p.bbox[0] <= cx0 + cw
            and p.bbox[3] >= cy0
            and p.bbox[1] <= cy0 + ch
            for poly in p.silhouettes()
        ]
        if not blockers:
            return GroundTruth(box_xywh_px=clip_box, visible_fraction=in_frame, **base)  # type: ignore[arg-type]
        return self._occluded_truth(clip_poly, clip_box, in_frame, blockers, base)

    def _occluded_truth(
        self,
        clip_poly: np.ndarray,
        clip_box: tuple[float, float, float, float],
        in_frame: float,
        blockers: list[np.ndarray],
        base: dict,
    ) -> GroundTruth:
        x0, y0, bw, bh = clip_box
        s = min(1.0, _MASK_MAX_PX / max(bw, bh, 1e-6))
        mw, mh = math.ceil(bw * s) + 2, math.ceil(bh * s) + 2
        origin = np.array([x0, y0]) - 1.0 / s
        target = np.zeros((mh, mw), np.uint8)
        cv2.fillConvexPoly(
            target, np.round((clip_poly - origin) * s * 16).astype(np.int32), 1, cv2.LINE_8, 4
        )
        total = int(np.count_nonzero(target))
        if total == 0:
            return GroundTruth(box_xywh_px=clip_box, visible_fraction=in_frame, **base)
        cover = np.zeros_like(target)
        for poly in blockers:
            cv2.fillConvexPoly(
                cover, np.round((poly - origin) * s * 16).astype(np.int32), 1, cv2.LINE_8, 4
            )
        visible = target & (1 - cover)
        n_vis = int(np.count_nonzero(visible))
        frac = in_frame * n_vis / total
        if n_vis == 0:
            return GroundTruth(box_xywh_px=None, visible_fraction=0.0, **base)
        ys, xs = np.nonzero(visible)
        vx0 = max(x0, origin[0] + xs.min() / s)
        vy0 = max(y0, origin[1] + ys.min() / s)
        vx1 = min(x0 + bw, origin[0] + (xs.max() + 1) / s)
        vy1 = min(y0 + bh, origin[1] + (ys.max() + 1) / s)
        box = (float(vx0), float(vy0), float(max(0.0, vx1 - vx0)), float(max(0.0, vy1 - vy0)))
        return GroundTruth(box_xywh_px=box, visible_fraction=float(frac), **base)

    # ----------------------------------------------------------------- sensor
    def _sensor(
        self,
        img: np.ndarray,
        pose: Pose,
        t_s: float,
        vel_ned: np.ndarray | None,
        yaw_rate_rad_s: float,
        ms: dict[str, float],
    ) -> np.ndarray:
        cam = self.scenario.camera
        t0 = time.perf_counter()
        if cam.exposure_s > 0 and (vel_ned is not None or yaw_rate_rad_s != 0.0):
            d = self._ego_motion_px(pose, vel_ned, yaw_rate_rad_s, cam.exposure_s)
            img = motion_blur(img, d[0], d[1])
        t1 = time.perf_counter()
        ms["blur"] = (t1 - t0) * 1e3
        gain = self.world.lighting.image_gain(t_s) * self._vignette_peak
        img = cv2.multiply(img, self._vignette, scale=gain / 255.0)
        rng = np.random.default_rng([self.scenario.seed, 99, self.frame_index(t_s) & 0xFFFFFFFF])
        img = self._noise.apply(img, rng)
        t2 = time.perf_counter()
        ms["gain_noise"] = (t2 - t1) * 1e3
        if cam.jpeg_quality is not None:
            img = apply_jpeg(img, cam.jpeg_quality)
        ms["jpeg"] = (time.perf_counter() - t2) * 1e3
        return img

    def _ego_motion_px(
        self, pose: Pose, vel_ned: np.ndarray | None, yaw_rate_rad_s: float, exposure_s: float
    ) -> tuple[float, float]:
        """Image motion of the scene at the image centre over the exposure."""
        w, h = self.width_px, self.height_px
        point = self.camera.ground_point(w / 2, h / 2, pose)
        if point is None:
            point = self.camera.camera_position_ned(pose) + 50.0 * self.camera.pixel_ray_ned(
                w / 2, h / 2, pose
            )
        v = np.zeros(3) if vel_ned is None else np.asarray(vel_ned, float)
        before = Pose(
            pose.north_m - v[0] * exposure_s,
            pose.east_m - v[1] * exposure_s,
            pose.down_m - v[2] * exposure_s,
            pose.roll_rad,
            pose.pitch_rad,
            pose.yaw_rad - yaw_rate_rad_s * exposure_s,
        )
        uv_now, _ = self.camera.project(point, pose)
        uv_then, depth = self.camera.project(point, before)
        if depth[0] <= 0 or not np.all(np.isfinite(uv_then)):
            return 0.0, 0.0
        d = uv_now[0] - uv_then[0]
        return float(d[0]), float(d[1])


_TEXTURE_CONTRAST = {"person": 0.14, "cyclist": 0.1, "car": 0.05, "boat": 0.05}


def _surface_texture(kind: str, rng: np.random.Generator) -> np.ndarray:
    """A small gain pattern (24, 24) around 1: fabric stripes or paint grain, per mover."""
    n = 24
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    angle = rng.uniform(0, np.pi)
    period = rng.uniform(2.5, 8.0)
    stripes = np.sin(2 * np.pi * (xx * np.cos(angle) + yy * np.sin(angle)) / period)
    grain = rng.standard_normal((n, n)).astype(np.float32)
    a = _TEXTURE_CONTRAST[kind]
    weight = rng.uniform(0.0, 1.0)
    return (1.0 + a * (weight * stripes + (1 - weight) * 0.6 * grain)).astype(np.float32)


def _sky_rows(rows_above_horizon: np.ndarray, height_px: int) -> np.ndarray:
    """Sky colours (n, 1, 3) uint8 for rows at negative offsets from the horizon."""
    f = np.clip(-rows_above_horizon / (0.6 * height_px), 0.0, 1.0)[:, None, None]
    sky = _HAZE_BGR * (1 - f) + _SKY_ZENITH_BGR * f
    return sky.astype(np.uint8)
