"""From a tracked box to a target estimate: angles, ground range, smoothing, velocity.

Pure and synchronous: the caller passes the time. The one camera model
(``follow.core.geometry.CameraModel``) gives the angles and the flat-ground ray cast; nothing
here projects on its own.

Per accepted box:

1. Bearing and elevation of the box centre from ``CameraModel.pixel_angles_deg``, and the
   horizontal bearing from the vehicle's heading from the centre's NED ray.
2. Range, from the feet: the ray through the box's bottom centre meets the flat ground
   (``CameraModel.ground_point``); that is the near edge of the footprint, so the point
   moves half ``target_depth_m`` (default ``target_width_m``) further along the ray to the
   target's centre.
   Range, from the centre (``range_cue: centre``, the default): on the target's first box
   with a feet range, the height above the ground at which the box centre's ray passes
   the target is learned (``centre_height_m``); from then on the centre's ray meets the
   plane at that height. A tracker's centre is surer than its size (a box that comes out
   short at both ends moves its bottom, which the feet read as a longer range, but its
   centre only by half the difference of the two ends), and the first box, nearest the
   one the operator drew, is the one whose extent is trusted (docs/control.md).
   The centre needs the whole box in view, the feet need the feet; a ray within
   ``min_ray_depression_deg`` of the horizon, missing its plane or landing beyond
   ``max_ground_range_m`` gives no range. Where the centre gives none the feet are tried,
   and where neither does, the box size and a known target height (or width) give the
   distance along the centre ray.
3. Gates reject a box whose centre jumps, whose area changes too fast, or whose range
   disagrees with the prediction; after ``gate_reset_frames`` rejections in a row the
   filter restarts on the new box (the tracker may be right and we wrong).
4. An alpha-beta filter on the target's ground position (NED) smooths it and estimates
   its velocity, clamped to ``max_target_speed_m_s``.

With a gimbal, each box is cast from the camera as the gimbal held it when the frame was
taken (``update(..., mount=...)``: the caller interpolates the gimbal's reported attitude
to the frame's time), so the range and the bearing stay right while the gimbal moves.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from follow.config.estimator import EstimatorConfig
from follow.core.geometry import CameraModel, CameraMount, Pose
from follow.core.types import TargetEstimate, Telemetry

__all__ = ["TargetEstimator", "TrackResultLike", "wrap_deg"]

_log = logging.getLogger(__name__)


class TrackResultLike(Protocol):
    """What the estimator reads of a tracker result (``tracker.TrackResult`` fits)."""

    @property
    def box_xywh(self) -> tuple[float, float, float, float]: ...

    @property
    def score(self) -> float: ...

    @property
    def lost(self) -> bool: ...


def wrap_deg(angle_deg: float) -> float:
    """Wrap an angle to [-180, 180)."""
    return (angle_deg + 180.0) % 360.0 - 180.0


@dataclass
class _FilterState:
    t_s: float
    north_m: float
    east_m: float
    vel_north_m_s: float
    vel_east_m_s: float
    box_xywh_px: tuple[float, float, float, float]
    bearing_deg: float
    elevation_deg: float
    bearing_body_deg: float
    los_pitch_deg: float


@dataclass(frozen=True)
class _Measurement:
    north_m: float
    east_m: float
    range_source: str


class TargetEstimator:
    """Turns tracker results into ``TargetEstimate`` values (see the module docstring)."""

    def __init__(self, camera: CameraModel, config: EstimatorConfig | None = None) -> None:
        self.camera = camera  # as mounted: its mount is the one without a gimbal's report
        self._view = camera  # the camera as it was for the box being judged
        self.config = config or EstimatorConfig()
        self._state: _FilterState | None = None
        self._gated_in_a_row = 0
        self._centre_height_m: float | None = None
        self.rejected_count = 0
        self.last_rejection: str | None = None

    @property
    def centre_height_m(self) -> float | None:
        """How high above the ground the box centre's ray passes the target, learned on
        its first box with a feet range; None until then (or with ``range_cue: feet``)."""
        return self._centre_height_m

    def reset(self) -> None:
        """Forget the target (a new selection): its filter and its learned centre height."""
        self._restart()
        self._centre_height_m = None
        self.last_rejection = None

    def restart(self) -> None:
        """Start the filter afresh on the next box (the tracker was sent elsewhere, so its
        next box need not continue the last), keeping the learned centre height."""
        self._restart()

    def _restart(self) -> None:
        self._state = None
        self._gated_in_a_row = 0

    def update(
        self,
        result: TrackResultLike | None,
        frame_size: tuple[int, int],
        telemetry: Telemetry,
        t_s: float,
        mount: CameraMount | None = None,
    ) -> TargetEstimate | None:
        """One tracker result (None: no result this frame) to an estimate, or None.

        ``frame_size`` is ``(width_px, height_px)`` of the frame the box refers to; boxes
        are rescaled to the camera model's resolution. ``mount`` is the camera's mount
        when the frame was taken (a gimbal's attitude then); None: the camera's own.
        """
        cfg = self.config
        self._view = self._camera_with(mount)
        if self._state is not None and not t_s - self._state.t_s <= cfg.stale_after_s:
            self._restart()
        box = self._usable_box(result, frame_size)
        pose = _pose(telemetry)
        if box is None or pose is None or result is None or not math.isfinite(t_s):
            return None
        measured = self._measure(box, pose)
        if measured is None:
            return self._reject("no range: the box gives no usable geometry")
        reason = self._gate(box, measured, pose, t_s)
        if reason is not None:
            self._gated_in_a_row += 1
            if self._gated_in_a_row < cfg.gate_reset_frames:
                return self._reject(reason)
            self._restart()
        self._gated_in_a_row = 0
        self._filter(box, measured, pose, t_s)
        return self._estimate(float(result.score), measured.range_source, pose)

    def _camera_with(self, mount: CameraMount | None) -> CameraModel:
        if mount is None or mount == self.camera.mount:
            return self.camera
        return dataclasses.replace(self.camera, mount=mount)

    def pixel_of(
        self,
        north_m: float,
        east_m: float,
        telemetry: Telemetry,
        frame_size: tuple[int, int],
        mount: CameraMount | None = None,
    ) -> tuple[float, float] | None:
        """Where a target standing at (``north_m``, ``east_m``) appears in a frame of
        ``frame_size`` (``(width_px, height_px)``) taken with ``mount`` (None: the
        camera's own): the pixel of its box centre, or None when it is behind the camera,
        outside the frame or the pose is unknown.

        The centre is taken at the learned ``centre_height_m`` above the ground (half of
        ``target_height_m`` before one is learned).
        """
        pose = _pose(telemetry)
        width, height = frame_size
        if pose is None or width <= 0 or height <= 0:
            return None
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            return None
        cfg = self.config
        rise_m = self._centre_height_m
        rise_m = cfg.target_height_m / 2.0 if rise_m is None else rise_m
        point = np.array([[north_m, east_m, cfg.ground_down_m - rise_m]])
        uv, _depth = self._camera_with(mount).project(point, pose)
        u, v = (float(x) for x in uv[0])
        k = self.camera.intrinsics
        if not (math.isfinite(u) and math.isfinite(v)):
            return None
        if not (0.0 <= u <= k.width_px and 0.0 <= v <= k.height_px):
            return None
        return u * width / k.width_px, v * height / k.height_px

    def _reject(self, reason: str) -> TargetEstimate | None:
        self.rejected_count += 1
        self.last_rejection = reason
        return None

    def _usable_box(
        self, result: TrackResultLike | None, frame_size: tuple[int, int]
    ) -> tuple[float, float, float, float] | None:
        if result is None or result.lost:
            return None
        score = float(result.score)
        if not (math.isfinite(score) and score >= self.config.min_score):
            return None
        width, height = frame_size
        if width <= 0 or height <= 0:
            return None
        k = self.camera.intrinsics
        sx, sy = k.width_px / width, k.height_px / height
        x, y, w, h = (float(v) for v in result.box_xywh)
        box = (x * sx, y * sy, w * sx, h * sy)
        if not all(math.isfinite(v) for v in box) or box[2] < 1.0 or box[3] < 1.0:
            return None
        cx, cy = box[0] + box[2] / 2.0, box[1] + box[3] / 2.0
        if not (0.0 <= cx <= k.width_px and 0.0 <= cy <= k.height_px):
            return None
        return box

    def _measure(self, box: tuple[float, float, float, float], pose: Pose) -> _Measurement | None:
        cfg = self.config
        k = self.camera.intrinsics
        _x, y, _w, h = box
        feet_visible = y + h < k.height_px - cfg.border_margin_px
        head_visible = y > cfg.border_margin_px
        feet: _Measurement | None = None
        if cfg.range_cue == "centre" and feet_visible and head_visible:
            if self._centre_height_m is None:
                feet = self._measure_feet(box, pose)
                if feet is not None:
                    self._centre_height_m = self._learn_centre_height(box, feet, pose)
            if self._centre_height_m is not None:
                centre = self._measure_centre(box, pose, self._centre_height_m)
                if centre is not None:
                    return centre
        if feet is None and feet_visible:
            feet = self._measure_feet(box, pose)
        if feet is not None:
            return feet
        return self._measure_from_size(box, pose, use_height=feet_visible and head_visible)

    def _measure_feet(
        self, box: tuple[float, float, float, float], pose: Pose
    ) -> _Measurement | None:
        # The box bottom is the near edge of the footprint: the target's centre lies
        # about half its depth further along the ray.
        cfg = self.config
        x, y, w, h = box
        depth_m = cfg.target_depth_m if cfg.target_depth_m is not None else cfg.target_width_m
        return self._cast(x + w / 2.0, y + h, pose, cfg.ground_down_m, depth_m / 2.0, "ground")

    def _learn_centre_height(
        self, box: tuple[float, float, float, float], feet: _Measurement, pose: Pose
    ) -> float | None:
        """The height above the ground at which the centre's ray reaches the target's
        horizontal distance (from its feet), bounded to (0, ``target_height_m``]."""
        cfg = self.config
        x, y, w, h = box
        origin = self._view.camera_position_ned(pose)
        ray = self._view.pixel_ray_ned(x + w / 2.0, y + h / 2.0, pose)
        horiz = math.hypot(float(ray[0]), float(ray[1]))
        if horiz <= 1e-9:
            return None
        distance_m = math.hypot(feet.north_m - origin[0], feet.east_m - origin[1])
        down_m = float(origin[2]) + distance_m / horiz * float(ray[2])
        height_m = cfg.ground_down_m - down_m
        if not math.isfinite(height_m):
            return None
        bounded = min(max(height_m, 0.05), cfg.target_height_m)
        if bounded != height_m:
            _log.warning(
                "the first box puts the target's centre %.2f m above the ground; ranging "
                "from %.2f m (estimator.target_height_m bounds it)",
                height_m,
                bounded,
            )
        else:
            _log.info("ranging from the box centre, %.2f m above the ground", bounded)
        return bounded

    def _measure_centre(
        self, box: tuple[float, float, float, float], pose: Pose, centre_height_m: float
    ) -> _Measurement | None:
        cfg = self.config
        x, y, w, h = box
        plane_down_m = cfg.ground_down_m - centre_height_m
        return self._cast(x + w / 2.0, y + h / 2.0, pose, plane_down_m, 0.0, "centre")

    def _cast(
        self, u_px: float, v_px: float, pose: Pose, plane_down_m: float, push_m: float,
        source: str,
    ) -> _Measurement | None:  # fmt: skip
        """Where the pixel's ray meets the plane ``down = plane_down_m``, moved ``push_m``
        further along the ray's horizontal direction; None for a ray within
        ``min_ray_depression_deg`` of the horizon, missing the plane, or landing beyond
        ``max_ground_range_m``."""
        cfg = self.config
        ray = self._view.pixel_ray_ned(u_px, v_px, pose)
        if _depression_deg(ray) < cfg.min_ray_depression_deg:
            return None
        point = self._view.ground_point(u_px, v_px, pose, plane_down_m)
        if point is None:
            return None
        horiz = math.hypot(float(ray[0]), float(ray[1]))
        if push_m > 0.0 and horiz > 1e-9:
            point = point + push_m / horiz * np.array([ray[0], ray[1], 0.0])
        if math.hypot(point[0] - pose.north_m, point[1] - pose.east_m) > cfg.max_ground_range_m:
            return None
        return _Measurement(float(point[0]), float(point[1]), source)

    def _measure_from_size(
        self, box: tuple[float, float, float, float], pose: Pose, use_height: bool
    ) -> _Measurement | None:
        cfg = self.config
        k = self.camera.intrinsics
        x, y, w, h = box
        v_centre = y + h / 2.0
        if use_height:
            distance_m = k.fy_px * cfg.target_height_m / h
        else:
            distance_m = k.fx_px * cfg.target_width_m / w
            if y > cfg.border_margin_px:  # only the bottom is cut: centre from the aspect prior
                v_centre = y + min(h, w * cfg.target_height_m / cfg.target_width_m) / 2.0
        ray = self._view.pixel_ray_ned(x + w / 2.0, v_centre, pose)
        point = self._view.camera_position_ned(pose) + distance_m * ray
        if not np.all(np.isfinite(point)):
            return None
        return _Measurement(float(point[0]), float(point[1]), "box")

    def _gate(
        self,
        box: tuple[float, float, float, float],
        measured: _Measurement,
        pose: Pose,
        t_s: float,
    ) -> str | None:
        state = self._state
        if state is None:
            return None
        cfg = self.config
        k = self.camera.intrinsics
        dt = max(t_s - state.t_s, 0.0)
        diag = math.hypot(k.width_px, k.height_px)
        px, py, pw, ph = state.box_xywh_px
        x, y, w, h = box
        jump = math.hypot(x + w / 2.0 - (px + pw / 2.0), y + h / 2.0 - (py + ph / 2.0))
        allowed_jump = diag * (0.1 + cfg.max_box_jump_frac * dt)
        if jump > allowed_jump:
            return f"box jump {jump:.0f} px > {allowed_jump:.0f} px"
        ratio = (w * h) / (pw * ph)
        allowed_ratio = cfg.max_box_scale_ratio ** max(1.0, dt / 0.2)
        if not 1.0 / allowed_ratio <= ratio <= allowed_ratio:
            return f"box area ratio {ratio:.2f} outside 1/{allowed_ratio:.2f}..{allowed_ratio:.2f}"
        pred_n = state.north_m + state.vel_north_m_s * dt
        pred_e = state.east_m + state.vel_east_m_s * dt
        range_pred = math.hypot(pred_n - pose.north_m, pred_e - pose.east_m)
        range_meas = math.hypot(measured.north_m - pose.north_m, measured.east_m - pose.east_m)
        allowed_range = cfg.max_range_jump_m + cfg.max_target_speed_m_s * dt
        if abs(range_meas - range_pred) > allowed_range:
            return f"range jump {abs(range_meas - range_pred):.1f} m > {allowed_range:.1f} m"
        return None

    def _angles(
        self, box: tuple[float, float, float, float], pose: Pose
    ) -> tuple[float, float, float, float]:
        """The box centre's bearing and elevation in the camera, its horizontal bearing
        from the heading and its line of sight's pitch from the horizon (deg)."""
        x, y, w, h = box
        u_c, v_c = x + w / 2.0, y + h / 2.0
        bearing, elevation = self._view.pixel_angles_deg(u_c, v_c)
        ray = self._view.pixel_ray_ned(u_c, v_c, pose)
        azimuth = math.degrees(math.atan2(float(ray[1]), float(ray[0])))
        los_pitch = -_depression_deg(ray)
        return bearing, elevation, wrap_deg(azimuth - math.degrees(pose.yaw_rad)), los_pitch

    def _filter(
        self, box: tuple[float, float, float, float], measured: _Measurement, pose: Pose, t_s: float
    ) -> None:
        cfg = self.config
        bearing, elevation, bearing_body, los_pitch = self._angles(box, pose)
        state = self._state
        if state is None or t_s <= state.t_s:
            if state is None:
                self._state = _FilterState(
                    t_s, measured.north_m, measured.east_m, 0.0, 0.0, box,
                    bearing, elevation, bearing_body, los_pitch,
                )  # fmt: skip
            return
        dt = t_s - state.t_s
        pred_n = state.north_m + state.vel_north_m_s * dt
        pred_e = state.east_m + state.vel_east_m_s * dt
        res_n, res_e = measured.north_m - pred_n, measured.east_m - pred_e
        vel_n = state.vel_north_m_s + cfg.beta / dt * res_n
        vel_e = state.vel_east_m_s + cfg.beta / dt * res_e
        speed = math.hypot(vel_n, vel_e)
        if speed > cfg.max_target_speed_m_s:
            vel_n, vel_e = (v * cfg.max_target_speed_m_s / speed for v in (vel_n, vel_e))
        a = cfg.angle_alpha
        state.t_s = t_s
        state.north_m = pred_n + cfg.alpha * res_n
        state.east_m = pred_e + cfg.alpha * res_e
        state.vel_north_m_s, state.vel_east_m_s = vel_n, vel_e
        state.box_xywh_px = box
        state.bearing_deg += a * wrap_deg(bearing - state.bearing_deg)
        state.elevation_deg += a * (elevation - state.elevation_deg)
        state.los_pitch_deg += a * (los_pitch - state.los_pitch_deg)
        state.bearing_body_deg = wrap_deg(
            state.bearing_body_deg + a * wrap_deg(bearing_body - state.bearing_body_deg)
        )

    def _estimate(self, score: float, range_source: str, pose: Pose) -> TargetEstimate:
        state = self._state
        assert state is not None
        k = self.camera.intrinsics
        x, y, w, h = state.box_xywh_px
        return TargetEstimate(
            t_s=state.t_s,
            box_xywh_px=state.box_xywh_px,
            score=score,
            bearing_deg=state.bearing_deg,
            elevation_deg=state.elevation_deg,
            range_m=math.hypot(state.north_m - pose.north_m, state.east_m - pose.east_m),
            range_source=range_source,
            error_x_norm=(x + w / 2.0 - k.cx_px) / (k.width_px / 2.0),
            error_y_norm=(y + h / 2.0 - k.cy_px) / (k.height_px / 2.0),
            target_vel_north_m_s=state.vel_north_m_s,
            target_vel_east_m_s=state.vel_east_m_s,
            valid=True,
            bearing_body_deg=state.bearing_body_deg,
            target_north_m=state.north_m,
            target_east_m=state.east_m,
            vehicle_height_m=pose.height_m,
            vehicle_yaw_deg=math.degrees(pose.yaw_rad),
            los_pitch_deg=state.los_pitch_deg,
        )


def _depression_deg(ray_ned: np.ndarray) -> float:
    """How far a unit NED ray points below the horizon (deg)."""
    return math.degrees(math.asin(max(-1.0, min(1.0, float(ray_ned[2])))))


def _pose(telemetry: Telemetry) -> Pose | None:
    values = (
        telemetry.north_m,
        telemetry.east_m,
        telemetry.down_m,
        telemetry.roll_deg,
        telemetry.pitch_deg,
        telemetry.yaw_deg,
    )
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        return None
    return Pose(
        north_m=telemetry.north_m,
        east_m=telemetry.east_m,
        down_m=telemetry.down_m,
        roll_rad=math.radians(telemetry.roll_deg),
        pitch_rad=math.radians(telemetry.pitch_deg),
        yaw_rad=math.radians(telemetry.yaw_deg),
    )
