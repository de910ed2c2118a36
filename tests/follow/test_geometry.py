"""The shared pinhole camera model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from follow.core.geometry import CameraIntrinsics, CameraModel, CameraMount, Pose


def test_intrinsics_focal_length_from_fov() -> None:
    k = CameraIntrinsics(640, 480, 90.0)
    assert k.fx_px == pytest.approx(320.0)
    assert k.cx_px == 320.0 and k.cy_px == 240.0


def test_point_straight_ahead_projects_to_centre_level_camera() -> None:
    cam = CameraModel(CameraIntrinsics(640, 480, 90.0), CameraMount(pitch_down_deg=0.0))
    pose = Pose(0.0, 0.0, -10.0, yaw_rad=math.radians(90.0))  # facing east
    uv, depth = cam.project(np.array([[0.0, 20.0, -10.0]]), pose)
    assert uv[0] == pytest.approx([320.0, 240.0])
    assert depth[0] == pytest.approx(20.0)


def test_point_right_and_below_moves_pixel_right_and_down() -> None:
    cam = CameraModel(CameraIntrinsics(640, 480, 90.0), CameraMount(pitch_down_deg=0.0))
    pose = Pose(0.0, 0.0, -10.0)
    uv, _ = cam.project(np.array([[10.0, 10.0, -5.0]]), pose)  # 10 m ahead, 10 right, 5 below
    assert uv[0, 0] == pytest.approx(320.0 + 320.0)
    assert uv[0, 1] == pytest.approx(240.0 + 320.0 * 0.5)


def test_ground_point_inverts_projection_with_pitch_and_attitude() -> None:
    cam = CameraModel(
        CameraIntrinsics(640, 480, 80.0),
        CameraMount(pitch_down_deg=35.0, offset_body_m=(0.1, 0.0, 0.05), stabilised=False),
    )
    pose = Pose(3.0, -2.0, -15.0, roll_rad=0.05, pitch_rad=-0.08, yaw_rad=1.1)
    target = np.array([[20.0, 5.0, 0.0]])
    uv, _ = cam.project(target, pose)
    back = cam.ground_point(float(uv[0, 0]), float(uv[0, 1]), pose)
    assert back is not None
    np.testing.assert_allclose(back, target[0], atol=1e-6)


def test_stabilised_gimbal_ignores_roll_and_pitch() -> None:
    cam = CameraModel(mount=CameraMount(pitch_down_deg=30.0, stabilised=True))
    level = Pose(0.0, 0.0, -10.0, yaw_rad=0.3)
    tilted = Pose(0.0, 0.0, -10.0, roll_rad=0.2, pitch_rad=-0.3, yaw_rad=0.3)
    p = np.array([[15.0, 4.0, 0.0]])
    np.testing.assert_allclose(cam.project(p, level)[0], cam.project(p, tilted)[0])


def test_behind_camera_is_nan_and_sky_ray_has_no_ground_point() -> None:
    cam = CameraModel(mount=CameraMount(pitch_down_deg=0.0))
    pose = Pose(0.0, 0.0, -10.0)
    uv, _ = cam.project(np.array([[-5.0, 0.0, 0.0]]), pose)
    assert np.isnan(uv).all()
    assert cam.ground_point(320.0, 0.0, pose) is None


def test_pixel_angles() -> None:
    cam = CameraModel(CameraIntrinsics(640, 480, 90.0))
    bearing, elevation = cam.pixel_angles_deg(640.0, 240.0)
    assert bearing == pytest.approx(45.0)
    assert elevation == pytest.approx(0.0)
    _, elevation = cam.pixel_angles_deg(320.0, 560.0)
    assert elevation == pytest.approx(45.0)
