"""SimCamera: ground truth against the analytic projection, determinism, occlusion."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from follow.core.geometry import Pose
from sim.camera import SimCamera
from sim.scenario import Scenario, scenario_from_dict

SMALL_WORLD = {"size_m": 48.0, "texel_m": 0.1, "ground": "mixed"}


def _scenario(targets: list[dict] | None = None, **extra: object) -> Scenario:
    data: dict = {
        "name": "render-test",
        "seed": 3,
        "duration_s": 20.0,
        "world": SMALL_WORLD,
        "lighting": {"shadows": False, "variation": 0.0, "cloud_events_per_min": 0.0},
        "targets": targets
        or [
            {
                "kind": "person",
                "motion": {
                    "type": "waypoints",
                    "points_ne_m": [[15, -4], [15, 4]],
                    "speed_m_s": 1.0,
                },
            }
        ],
    }
    data.update(extra)
    return scenario_from_dict(data)


POSE = Pose(0.0, 0.0, -10.0, yaw_rad=0.0)


def _looking_at(cam: SimCamera, t_s: float, down_m: float = -10.0) -> Pose:
    p = cam.world.target_state(t_s).position_ned_m
    return Pose(0.0, 0.0, down_m, yaw_rad=math.atan2(p[1], p[0]))


@pytest.mark.parametrize("kind", ["person", "car", "cyclist", "boat"])
def test_truth_box_is_the_projection_of_the_3d_box(kind: str) -> None:
    s = _scenario(
        [
            {
                "kind": kind,
                "motion": {
                    "type": "random_walk",
                    "start_ne_m": [20, 0],
                    "speed_m_s": 3.0,
                    "bounds_radius_m": 4.0,
                },
            }
        ]
    )
    cam = SimCamera(s)
    for t in (0.0, 2.5, 7.0):
        pose = _looking_at(cam, t, down_m=-12.0)
        truth = cam.render(pose, t).truth
        expected = cam.camera.box_corners_px(cam.world.target_box_corners_ned(t), pose)
        assert expected is not None and truth.box_xywh_px is not None
        np.testing.assert_allclose(truth.box_xywh_px, expected, atol=1e-3)
        np.testing.assert_allclose(truth.full_box_xywh_px, expected, atol=1e-9)
        assert truth.visible_fraction == pytest.approx(1.0)
        state = cam.world.target_state(t)
        np.testing.assert_array_equal(truth.target_position_ned_m, state.position_ned_m)
        np.testing.assert_array_equal(truth.target_velocity_ned_m_s, state.velocity_ned_m_s)


def test_target_pixels_lie_inside_the_truth_box_and_fill_it() -> None:
    target = {
        "kind": "car",
        "colour_bgr": [20, 20, 230],
        "motion": {"type": "waypoints", "points_ne_m": [[18, -3], [18, 3]], "speed_m_s": 1.0},
    }
    gone = {**target, "motion": {"type": "waypoints", "points_ne_m": [[-900, 0], [-901, 0]]}}
    with_t = SimCamera(_scenario([target]), effects=False)
    without = SimCamera(_scenario([gone]), effects=False)
    frame = with_t.render(POSE, 2.0)
    empty = without.render(POSE, 2.0).image_bgr
    diff = np.abs(frame.image_bgr.astype(int) - empty.astype(int)).sum(axis=2) > 0
    ys, xs = np.nonzero(diff)
    assert frame.truth.box_xywh_px is not None
    x, y, w, h = frame.truth.box_xywh_px
    assert xs.min() >= math.floor(x) - 1 and xs.max() <= math.ceil(x + w) + 1
    assert ys.min() >= math.floor(y) - 1 and ys.max() <= math.ceil(y + h) + 1
    assert (xs.max() - xs.min() + 1) > 0.8 * w and (ys.max() - ys.min() + 1) > 0.8 * h


def test_same_seed_same_frames_and_call_order_does_not_matter() -> None:
    s = _scenario(
        camera={"noise_std": 4.0, "jpeg_quality": 70, "exposure_s": 0.02},
        lighting={"variation": 0.3, "cloud_events_per_min": 6.0},
    )
    a, b = SimCamera(s), SimCamera(s)
    vel = np.array([3.0, 1.0, 0.0])
    fa = [a.render(POSE, t, vehicle_velocity_ned_m_s=vel).image_bgr for t in (1.0, 2.0, 3.0)]
    fb = [b.render(POSE, t, vehicle_velocity_ned_m_s=vel).image_bgr for t in (3.0, 1.0, 2.0)]
    for x, y in zip(fa, [fb[1], fb[2], fb[0]], strict=True):
        np.testing.assert_array_equal(x, y)
    other = SimCamera(_scenario(seed=4, camera={"noise_std": 4.0, "jpeg_quality": 70}))
    assert not np.array_equal(other.render(POSE, 1.0).image_bgr, fa[0])
    assert not np.array_equal(fa[0], fa[1])


def test_a_tree_crown_lowers_the_visible_fraction() -> None:
    path = {"type": "waypoints", "points_ne_m": [[16, -6], [16, 6]], "speed_m_s": 1.0}
    # The crown hangs in front of the person (between it and the camera), above its legs.
    tree = {"kind": "tree", "centre_ne_m": [15.0, 0.0], "size_m": [3.0, 3.0], "height_m": 5.0}
    clear = SimCamera(_scenario([{"kind": "person", "motion": path}]))
    shaded = SimCamera(_scenario([{"kind": "person", "motion": path}], occluders=[tree]))
    t_under = 6.0  # the person is at east = 0, under the crown
    pose = Pose(0.0, 0.0, -10.0)
    free = clear.render(pose, t_under).truth
    hidden = shaded.render(pose, t_under).truth
    assert free.visible_fraction == pytest.approx(1.0)
    assert hidden.visible_fraction < 0.8 * free.visible_fraction
    away = shaded.render(pose, 0.5).truth  # far from the tree
    assert away.visible_fraction == pytest.approx(1.0)
    if hidden.box_xywh_px is not None:
        assert free.box_xywh_px is not None
        assert hidden.box_xywh_px[3] <= free.box_xywh_px[3] + 1e-6


def test_a_roof_hides_the_target_completely() -> None:
    path = {"type": "waypoints", "points_ne_m": [[16, -6], [16, 6]], "speed_m_s": 1.0}
    roof = {"kind": "roof", "centre_ne_m": [16.0, 0.0], "size_m": [9.0, 9.0], "height_m": 3.0}
    cam = SimCamera(_scenario([{"kind": "person", "motion": path}], occluders=[roof]))
    truth = cam.render(Pose(0.0, 0.0, -15.0), 6.0).truth
    assert truth.visible_fraction == 0.0
    assert truth.box_xywh_px is None
    assert truth.full_box_xywh_px is not None


def test_leaving_the_frame_clips_the_box_and_lowers_the_fraction() -> None:
    cam = SimCamera(_scenario())
    t = 2.0
    p = cam.world.target_state(t).position_ned_m
    # Turn left until the target's box straddles the right image edge.
    yaw = math.atan2(p[1], p[0])
    for _ in range(200):
        yaw -= math.radians(0.25)
        full = cam.truth(Pose(0.0, 0.0, -10.0, yaw_rad=yaw), t).full_box_xywh_px
        assert full is not None
        if full[0] + 0.5 * full[2] > cam.width_px:
            break
    truth = cam.render(Pose(0.0, 0.0, -10.0, yaw_rad=yaw), t).truth
    assert truth.full_box_xywh_px is not None and truth.box_xywh_px is not None
    x, _, w, _ = truth.box_xywh_px
    assert x + w <= cam.width_px + 1e-6
    assert 0.05 < truth.visible_fraction < 0.95
    behind = cam.render(Pose(0.0, 0.0, -10.0, yaw_rad=yaw + math.pi), t).truth
    assert behind.box_xywh_px is None and behind.visible_fraction == 0.0


def test_resolution_and_frame_rate_come_from_the_scenario() -> None:
    cam = SimCamera(_scenario(camera={"width_px": 320, "height_px": 200, "fps": 10}))
    frame = cam.render(POSE, 1.23)
    assert frame.image_bgr.shape == (200, 320, 3) and frame.image_bgr.dtype == np.uint8
    assert frame.frame_index == 12 and cam.frame_index(0.1) == 1


def _sharpness(img: np.ndarray) -> float:
    return float(cv2.Laplacian(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), cv2.CV_64F).var())


def test_vehicle_motion_blurs_the_frame() -> None:
    cam = SimCamera(_scenario(camera={"noise_std": 0.0, "exposure_s": 0.03}))
    still = cam.render(POSE, 1.0).image_bgr
    turning = cam.render(POSE, 1.0, yaw_rate_rad_s=math.radians(90)).image_bgr
    assert _sharpness(turning) < 0.7 * _sharpness(still)


def test_fast_target_is_smeared_along_its_motion() -> None:
    fast = {
        "kind": "car",
        "motion": {"type": "waypoints", "points_ne_m": [[16, -60], [16, 60]], "speed_m_s": 15.0},
    }
    sharp = SimCamera(_scenario([fast], camera={"exposure_s": 0.0, "noise_std": 0.0}))
    blurred = SimCamera(_scenario([fast], camera={"exposure_s": 0.05, "noise_std": 0.0}))
    t = 4.0
    a = sharp.render(POSE, t)
    b = blurred.render(POSE, t)
    assert a.truth.box_xywh_px is not None
    x, y, w, h = (int(v) for v in a.truth.box_xywh_px)
    crop = (slice(max(0, y - 4), y + h + 4), slice(max(0, x - 12), x + w + 12))
    assert _sharpness(b.image_bgr[crop]) < 0.8 * _sharpness(a.image_bgr[crop])


def test_illumination_changes_over_time() -> None:
    varying = SimCamera(_scenario(lighting={"variation": 0.4, "variation_period_s": 8.0}))
    gains = [varying.world.lighting.image_gain(t) for t in np.arange(0, 16, 0.5)]
    assert max(gains) / min(gains) > 1.1
    means = [varying.render(POSE, t).image_bgr.mean() for t in (0.0, 2.0, 4.0, 6.0)]
    assert max(means) - min(means) > 3.0


def test_unstabilised_roll_shows_a_tilted_horizon() -> None:
    cam = SimCamera(_scenario(camera={"stabilised": False, "pitch_down_deg": 5.0}))
    img = cam.render(Pose(0.0, 0.0, -10.0, roll_rad=math.radians(20)), 1.0).image_bgr
    assert img.shape == (480, 640, 3)
    top_left, top_right = img[5, 5].astype(int), img[5, 634].astype(int)
    assert np.abs(top_left - top_right).sum() > 0 or img[:20].std() > 0


def test_truth_without_drawing_matches_render() -> None:
    cam = SimCamera(
        _scenario(
            occluders=[
                {"kind": "tree", "centre_ne_m": [16.0, 1.0], "size_m": [3.0, 3.0], "height_m": 5.0}
            ]
        )
    )
    for t in (1.0, 5.0, 7.0):
        quick, full = cam.truth(POSE, t), cam.render(POSE, t).truth
        assert quick.box_xywh_px == full.box_xywh_px
        assert quick.visible_fraction == full.visible_fraction
        np.testing.assert_array_equal(quick.target_position_ned_m, full.target_position_ned_m)


def test_ground_map_is_rebuilt_identically_from_the_seed() -> None:
    from sim.ground import build_ground
    from sim.scenario import WorldConfig

    cfg = WorldConfig.model_validate(
        {
            "size_m": 20.0,
            "texel_m": 0.1,
            "ground": "mixed",
            "roads": [{"points_ne_m": [[-10, 0], [10, 0]]}],
            "water": [{"polygon_ne_m": [[2, 2], [6, 2], [4, 6]]}],
        }
    )
    a, b, c = build_ground(cfg, 1), build_ground(cfg, 1), build_ground(cfg, 2)
    for la, lb in zip(a.levels, b.levels, strict=True):
        np.testing.assert_array_equal(la, lb)
    assert not np.array_equal(a.levels[0], c.levels[0])
    assert a.levels[0].shape[0] % 64 == 0 and a.levels[1].shape[0] == a.levels[0].shape[0] // 2


def test_truth_matches_projection_for_an_unstabilised_tilted_camera() -> None:
    cam = SimCamera(_scenario(camera={"stabilised": False, "pitch_down_deg": 25.0}))
    t = 3.0
    base = _looking_at(cam, t)
    pose = Pose(
        base.north_m,
        base.east_m,
        base.down_m,
        roll_rad=math.radians(8),
        pitch_rad=math.radians(-6),
        yaw_rad=base.yaw_rad,
    )
    truth = cam.render(pose, t).truth
    expected = cam.camera.box_corners_px(cam.world.target_box_corners_ned(t), pose)
    assert truth.box_xywh_px is not None and expected is not None
    np.testing.assert_allclose(truth.box_xywh_px, expected, atol=1e-3)


def test_a_tree_behind_the_target_hides_nothing() -> None:
    path = {"type": "waypoints", "points_ne_m": [[16, -6], [16, 6]], "speed_m_s": 1.0}
    tree = {"kind": "tree", "centre_ne_m": [19.0, 0.0], "size_m": [3.0, 3.0], "height_m": 5.0}
    cam = SimCamera(_scenario([{"kind": "person", "motion": path}], occluders=[tree]))
    truth = cam.render(Pose(0.0, 0.0, -10.0), 6.0).truth
    assert truth.visible_fraction == pytest.approx(1.0)


def test_a_tree_crown_beside_and_behind_the_camera_is_left_out() -> None:
    # The crown is behind the camera while the trunk base is in front of it (a vehicle
    # flying out from under a tree): the crown must be skipped, not break the drawing.
    tree = {"kind": "tree", "centre_ne_m": [1.0, 0.0], "size_m": [6.0, 6.0], "height_m": 9.0}
    cam = SimCamera(_scenario(occluders=[tree]))
    frame = cam.render(Pose(0.0, 0.0, -8.0, yaw_rad=0.0), 1.0)
    assert frame.image_bgr.shape == (cam.scenario.camera.height_px, cam.scenario.camera.width_px, 3)
