"""The one pinhole camera model of siamfollow, shared by the sim renderer and the app.

Pure numpy, no other project imports, so that ``sim/`` may use it.

Frames and conventions:

- World: local NED (north, east, down) in metres, origin at home. The ground is the
  plane ``down = ground_down_m`` (0 by default).
- Body: FRD (forward, right, down), rotated from NED by yaw, then pitch, then roll (ZYX).
- Camera (optical): x right, y down, z along the optical axis.
- Pixels: continuous coordinates, ``(0, 0)`` is the top-left corner of the top-left pixel,
  the image centre is ``(width/2, height/2)``.
- Mount: the camera looks forward, pitched down by ``pitch_down_deg``. With a stabilised
  gimbal the camera ignores the vehicle's roll and pitch and keeps only its yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "CameraIntrinsics",
    "CameraModel",
    "CameraMount",
    "Pose",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_ned_from_body",
]

_R_BODY_FROM_OPTICAL = np.array(
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
)  # columns: optical x, y, z expressed in body FRD


def rot_x(angle_rad: float) -> np.ndarray:
    """Rotation matrix about the x axis (active, right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation matrix about the y axis (active, right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation matrix about the z axis (active, right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_ned_from_body(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """``R`` such that ``v_ned = R @ v_body`` for ZYX Euler angles."""
    return rot_z(yaw_rad) @ rot_y(pitch_rad) @ rot_x(roll_rad)


@dataclass(frozen=True)
class Pose:
    """Vehicle pose: NED position in metres and ZYX Euler attitude in radians."""

    north_m: float
    east_m: float
    down_m: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    @property
    def position_ned_m(self) -> np.ndarray:
        """Position as a length-3 array (north, east, down)."""
        return np.array([self.north_m, self.east_m, self.down_m])

    @property
    def height_m(self) -> float:
        """Height above the ``down = 0`` ground plane."""
        return -self.down_m


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics from a resolution and a horizontal field of view."""

    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 80.0

    def __post_init__(self) -> None:
        if self.width_px <= 0 or self.height_px <= 0:
            raise ValueError(f"resolution must be positive, got {self.width_px}x{self.height_px}")
        if not 1.0 <= self.hfov_deg <= 170.0:
            raise ValueError(f"hfov_deg must be in [1, 170], got {self.hfov_deg}")

    @property
    def fx_px(self) -> float:
        """Focal length in pixels (square pixels, so also ``fy``)."""
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy_px(self) -> float:
        """Vertical focal length in pixels (equal to ``fx_px``)."""
        return self.fx_px

    @property
    def cx_px(self) -> float:
        """Principal point x (image centre)."""
        return self.width_px / 2.0

    @property
    def cy_px(self) -> float:
        """Principal point y (image centre)."""
        return self.height_px / 2.0

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view implied by the aspect ratio."""
        return math.degrees(2.0 * math.atan((self.height_px / 2.0) / self.fy_px))

    def matrix(self) -> np.ndarray:
        """The 3x3 intrinsic matrix K."""
        return np.array(
            [[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]]
        )


@dataclass(frozen=True)
class CameraMount:
    """Body-to-camera transform: orientation angles and lever arm."""

    pitch_down_deg: float = 30.0
    yaw_deg: float = 0.0
    roll_deg: float = 0.0
    offset_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stabilised: bool = True

    def rotation_body_from_camera(self) -> np.ndarray:
        """``R`` such that ``v_body = R @ v_camera``."""
        return (
            rot_z(math.radians(self.yaw_deg))
            @ rot_y(-math.radians(self.pitch_down_deg))
            @ rot_x(math.radians(self.roll_deg))
            @ _R_BODY_FROM_OPTICAL
        )


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera on a vehicle: projection, rays and ground intersection."""

    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    mount: CameraMount = field(default_factory=CameraMount)

    def rotation_ned_from_camera(self, pose: Pose) -> np.ndarray:
        """Camera orientation in NED for a vehicle pose (gimbal-aware)."""
        if self.mount.stabilised:
            r_body = rot_z(pose.yaw_rad)
        else:
            r_body = rotation_ned_from_body(pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
        return r_body @ self.mount.rotation_body_from_camera()

    def camera_position_ned(self, pose: Pose) -> np.ndarray:
        """Camera centre in NED (vehicle position plus the rotated lever arm)."""
        r_body = rotation_ned_from_body(pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
        return pose.position_ned_m + r_body @ np.asarray(self.mount.offset_body_m, dtype=float)

    def world_to_camera(self, points_ned: np.ndarray, pose: Pose) -> np.ndarray:
        """Points (N, 3) in NED to camera coordinates (N, 3)."""
        pts = np.atleast_2d(np.asarray(points_ned, dtype=float))
        r = self.rotation_ned_from_camera(pose)
        return (pts - self.camera_position_ned(pose)) @ r  # == (R^T (p - c))^T

    def project(self, points_ned: np.ndarray, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """Project NED points to pixels.

        Returns ``(uv_px (N, 2), depth_m (N,))``. Points behind the camera get NaN pixels.
        """
        pc = self.world_to_camera(points_ned, pose)
        depth = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.intrinsics.fx_px * pc[:, 0] / depth + self.intrinsics.cx_px
            v = self.intrinsics.fy_px * pc[:, 1] / depth + self.intrinsics.cy_px
        uv = np.stack([u, v], axis=1)
        uv[depth <= 1e-6] = np.nan
        return uv, depth

    def pixel_ray_camera(self, u_px: float, v_px: float) -> np.ndarray:
        """Unit ray through a pixel in camera coordinates."""
        k = self.intrinsics
        ray = np.array([(u_px - k.cx_px) / k.fx_px, (v_px - k.cy_px) / k.fy_px, 1.0])
        return ray / np.linalg.norm(ray)

    def pixel_ray_ned(self, u_px: float, v_px: float, pose: Pose) -> np.ndarray:
        """Unit ray through a pixel in NED."""
        return self.rotation_ned_from_camera(pose) @ self.pixel_ray_camera(u_px, v_px)

    def pixel_angles_deg(self, u_px: float, v_px: float) -> tuple[float, float]:
        """Bearing (right positive) and elevation (down positive) of a pixel from the
        optical axis, in degrees, in the camera frame."""
        k = self.intrinsics
        bearing = math.degrees(math.atan2(u_px - k.cx_px, k.fx_px))
        x_norm = (u_px - k.cx_px) / k.fx_px
        elevation = math.degrees(
            math.atan2((v_px - k.cy_px) / k.fy_px, math.sqrt(1.0 + x_norm * x_norm))
        )
        return bearing, elevation

    def ground_point(
        self, u_px: float, v_px: float, pose: Pose, ground_down_m: float = 0.0
    ) -> np.ndarray | None:
        """Where the pixel's ray meets the flat ground ``down = ground_down_m``.

        Returns the NED point, or None when the ray does not point down at the ground.
        """
        origin = self.camera_position_ned(pose)
        ray = self.pixel_ray_ned(u_px, v_px, pose)
        if ray[2] <= 1e-6:
            return None
        t = (ground_down_m - origin[2]) / ray[2]
        if t <= 0.0:
            return None
        return origin + t * ray

    def box_corners_px(
        self, points_ned: np.ndarray, pose: Pose
    ) -> tuple[float, float, float, float] | None:
        """Axis-aligned pixel box ``(x, y, w, h)`` enclosing the projected points, unclipped.

        None when any point is behind the camera.
        """
        uv, depth = self.project(points_ned, pose)
        if np.any(depth <= 1e-6):
            return None
        x0, y0 = uv.min(axis=0)
        x1, y1 = uv.max(axis=0)
        return float(x0), float(y0), float(x1 - x0), float(y1 - y0)
