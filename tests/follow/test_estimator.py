"""Target estimator: ground range, box-size fallback, velocity, gates and bad input."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from follow.config import EstimatorConfig
from follow.core.geometry import CameraIntrinsics, CameraModel, CameraMount, Pose
from follow.core.types import Telemetry
from follow.estimation.estimator import TargetEstimator, wrap_deg

CAMERA = CameraModel(CameraIntrinsics(640, 480, 80.0), CameraMount(pitch_down_deg=30.0))
FRAME = (640, 480)


@dataclass(frozen=True)
class Result:
    box_xywh: tuple[float, float, float, float]
    score: float = 0.9
    lost: bool = False


def _telemetry(
    n: float = 0.0,
    e: float = 0.0,
    height: float = 10.0,
    yaw: float = 0.0,
    roll: float = 0.0,
    pitch: float = 0.0,
) -> Telemetry:
    return Telemetry(
        north_m=n,
        east_m=e,
        down_m=-height,
        yaw_deg=yaw,
        roll_deg=roll,
        pitch_deg=pitch,
        relative_altitude_m=height,
    )


def _pose(t: Telemetry) -> Pose:
    return Pose(
        t.north_m,
        t.east_m,
        t.down_m,
        math.radians(t.roll_deg),
        math.radians(t.pitch_deg),
        math.radians(t.yaw_deg),
    )


def _box(
    camera: CameraModel,
    target_ne: tuple[float, float],
    telem: Telemetry,
    height_m: float = 1.7,
    width_m: float = 0.5,
) -> tuple[float, float, float, float]:
    n, e = target_ne
    r = width_m / 2.0
    corners = np.array(
        [[n + dn, e + de, d] for dn in (-r, r) for de in (-r, r) for d in (0.0, -height_m)]
    )
    box = camera.box_corners_px(corners, _pose(telem))
    assert box is not None
    return box


@pytest.mark.parametrize("cue, source", [("feet", "ground"), ("centre", "centre")])
@pytest.mark.parametrize("target", [(15.0, 0.0), (20.0, 4.0), (12.0, -3.0), (30.0, 2.0)])
def test_ground_range_from_the_feet(target: tuple[float, float], cue: str, source: str) -> None:
    telem = _telemetry()
    est = TargetEstimator(CAMERA, EstimatorConfig(range_cue=cue)).update(
        Result(_box(CAMERA, target, telem)), FRAME, telem, 0.0
    )
    assert est is not None and est.range_source == source
    truth = math.hypot(*target)
    assert est.range_m == pytest.approx(truth, rel=0.02)
    assert est.bearing_body_deg == pytest.approx(
        math.degrees(math.atan2(target[1], target[0])), abs=1.5
    )
    assert est.vehicle_height_m == 10.0


@pytest.mark.parametrize("cue, source", [("feet", "ground"), ("centre", "centre")])
def test_ground_range_with_an_unstabilised_camera_and_attitude(cue: str, source: str) -> None:
    camera = CameraModel(CameraIntrinsics(640, 480, 80.0), CameraMount(30.0, stabilised=False))
    telem = _telemetry(n=5.0, e=-2.0, yaw=30.0, roll=5.0, pitch=-8.0)
    target = (5.0 + 15.0 * math.cos(math.radians(35)), -2.0 + 15.0 * math.sin(math.radians(35)))
    estimator = TargetEstimator(camera, EstimatorConfig(range_cue=cue))
    est = estimator.update(Result(_box(camera, target, telem)), FRAME, telem, 0.0)
    assert est is not None and est.range_source == source
    assert est.range_m == pytest.approx(15.0, rel=0.05)
    assert est.bearing_body_deg == pytest.approx(5.0, abs=2.0)


def _shrunk(box: tuple[float, float, float, float], px: float) -> tuple[float, float, float, float]:
    """The box ``px`` shorter at each end: a size regression that comes out short."""
    x, y, w, h = box
    return (x, y + px, w, h - 2.0 * px)


def test_a_box_short_at_both_ends_leaves_the_centre_range_true() -> None:
    # SiamAPN's boxes in the sim: 7 px short of a 50 px person, the bottom 4 px high.
    telem = _telemetry(height=9.5)
    ranges = {}
    for cue in ("feet", "centre"):
        estimator = TargetEstimator(CAMERA, EstimatorConfig(range_cue=cue))
        first = estimator.update(Result(_box(CAMERA, (15.0, 0.0), telem)), FRAME, telem, 0.0)
        assert first is not None and first.range_m == pytest.approx(15.0, rel=0.01)
        est = None
        for i in range(1, 40):  # the target walks in to 12 m; the boxes come out short
            t = i / 20.0
            target = (15.0 - 3.0 * i / 39, 0.0)
            box = _shrunk(_box(CAMERA, target, telem), 3.5)
            est = estimator.update(Result(box), FRAME, telem, t)
        assert est is not None
        ranges[cue] = est.range_m
    # the same 12 m target: the feet read it 0.2 m beyond, the centre at it
    assert ranges["feet"] - 12.0 > 0.15
    assert ranges["centre"] == pytest.approx(12.0, abs=0.05)
    assert estimator.centre_height_m == pytest.approx(0.85, abs=0.1)


def test_the_centre_height_is_kept_across_a_restart_and_forgotten_on_reset() -> None:
    estimator = TargetEstimator(CAMERA, EstimatorConfig(stale_after_s=0.5))
    telem = _telemetry()
    assert estimator.update(Result(_box(CAMERA, (12.0, 0.0), telem, height_m=1.2)), FRAME,
                            telem, 0.0)  # fmt: skip
    learned = estimator.centre_height_m
    assert learned == pytest.approx(0.6, abs=0.08)
    # after a gap the filter restarts on the same target: a shrunk box still reads true
    box = _shrunk(_box(CAMERA, (18.0, 1.0), telem, height_m=1.2), 2.0)
    est = estimator.update(Result(box), FRAME, telem, 2.0)
    assert est is not None and est.range_source == "centre"
    assert estimator.centre_height_m == learned
    assert est.range_m == pytest.approx(math.hypot(18.0, 1.0), rel=0.01)
    estimator.reset()
    assert estimator.centre_height_m is None
    est = estimator.update(Result(_box(CAMERA, (18.0, 1.0), telem)), FRAME, telem, 3.0)
    assert est is not None and estimator.centre_height_m == pytest.approx(0.85, abs=0.1)


def test_a_box_cut_at_the_top_ranges_from_the_feet() -> None:
    telem = _telemetry()
    estimator = TargetEstimator(CAMERA, EstimatorConfig(max_box_scale_ratio=10.0))
    assert estimator.update(Result(_box(CAMERA, (15.0, 0.0), telem)), FRAME, telem, 0.0)
    x, y, w, h = _box(CAMERA, (15.5, 0.0), telem)
    cut = (x, 0.0, w, y + h)  # the head above the image: the centre is not the target's
    est = estimator.update(Result(cut), FRAME, telem, 0.05)
    assert est is not None and est.range_source == "ground"
    assert est.range_m == pytest.approx(15.5, rel=0.02)


def test_a_long_target_is_ranged_to_its_centre_with_its_depth() -> None:
    # A 4.4 x 1.8 x 1.5 m car 20 m ahead, seen from behind: its box bottom is the rear
    # bumper, 2.2 m short of its centre.
    telem = _telemetry(height=15.0)
    corners = np.array(
        [[20.0 + dn, de, d] for dn in (-2.2, 2.2) for de in (-0.9, 0.9) for d in (0.0, -1.5)]
    )
    box = CAMERA.box_corners_px(corners, _pose(telem))
    assert box is not None
    ranges = {}
    for depth in (None, 4.4):
        for cue in ("feet", "centre"):
            cfg = EstimatorConfig(range_cue=cue, target_depth_m=depth, target_height_m=1.5)
            est = TargetEstimator(CAMERA, cfg).update(Result(box), FRAME, telem, 0.0)
            assert est is not None
            ranges[depth, cue] = est.range_m
    assert ranges[None, "feet"] == pytest.approx(20.0 - 2.2 + 0.25, abs=0.1)  # a person's
    assert ranges[4.4, "feet"] == pytest.approx(20.0, rel=0.01)
    assert ranges[4.4, "centre"] == pytest.approx(20.0, rel=0.01)


def test_box_fallback_near_the_horizon() -> None:
    camera = CameraModel(CameraIntrinsics(640, 480, 80.0), CameraMount(pitch_down_deg=0.0))
    telem = _telemetry(height=2.0)
    target = (60.0, 0.0)  # feet ray about 1.9 deg below the horizon: ill-conditioned
    est = TargetEstimator(camera).update(Result(_box(camera, target, telem)), FRAME, telem, 0.0)
    assert est is not None and est.range_source == "box"
    assert est.range_m == pytest.approx(60.0, rel=0.1)


def test_box_fallback_when_the_feet_are_cut_off() -> None:
    telem = _telemetry()
    x, y, w, _ = _box(CAMERA, (9.0, 0.0), telem)
    cut = (x, y, w, 480.0 - y)  # bottom clipped at the image edge
    est = TargetEstimator(CAMERA).update(Result(cut), FRAME, telem, 0.0)
    assert est is not None and est.range_source == "box"
    assert est.range_m == pytest.approx(9.0, rel=0.2)


def test_boxes_are_rescaled_from_the_frame_size() -> None:
    telem = _telemetry()
    x, y, w, h = _box(CAMERA, (15.0, 2.0), telem)
    est = TargetEstimator(CAMERA).update(
        Result((2 * x, 2 * y, 2 * w, 2 * h)), (1280, 960), telem, 0.0
    )
    assert est is not None and est.range_m == pytest.approx(math.hypot(15.0, 2.0), rel=0.04)


def test_velocity_of_a_walking_target_converges() -> None:
    estimator = TargetEstimator(CAMERA)
    telem = _telemetry()
    est = None
    for i in range(60):
        t = i / 20.0
        target = (12.0 + 1.5 * t, 1.0 * t - 1.0)
        est = estimator.update(Result(_box(CAMERA, target, telem)), FRAME, telem, t)
    assert est is not None
    assert est.target_vel_north_m_s == pytest.approx(1.5, abs=0.15)
    assert est.target_vel_east_m_s == pytest.approx(1.0, abs=0.15)
    assert est.target_north_m == pytest.approx(12.0 + 1.5 * 59 / 20, abs=0.6)


def test_velocity_is_clamped() -> None:
    cfg = EstimatorConfig(
        max_target_speed_m_s=2.0,
        max_range_jump_m=100.0,
        max_box_jump_frac=20.0,
        max_box_scale_ratio=10.0,
    )
    estimator = TargetEstimator(CAMERA, cfg)
    telem = _telemetry()
    est = None
    for i in range(20):
        t = i / 10.0
        est = estimator.update(Result(_box(CAMERA, (12.0 + 8.0 * t, 0.0), telem)), FRAME, telem, t)
    assert est is not None
    assert math.hypot(est.target_vel_north_m_s, est.target_vel_east_m_s) <= 2.0 + 1e-9


def test_jumps_are_gated_then_accepted_after_a_run() -> None:
    cfg = EstimatorConfig(gate_reset_frames=4)
    estimator = TargetEstimator(CAMERA, cfg)
    telem = _telemetry()
    near, far = _box(CAMERA, (12.0, 0.0), telem), _box(CAMERA, (25.0, 8.0), telem)
    assert estimator.update(Result(near), FRAME, telem, 0.0) is not None
    outcomes = [estimator.update(Result(far), FRAME, telem, 0.05 * (i + 1)) for i in range(4)]
    assert outcomes[:3] == [None, None, None]
    assert estimator.rejected_count == 3 and estimator.last_rejection is not None
    assert outcomes[3] is not None
    assert outcomes[3].range_m == pytest.approx(math.hypot(25.0, 8.0), rel=0.05)


def test_range_jump_is_gated() -> None:
    estimator = TargetEstimator(CAMERA, EstimatorConfig(max_box_scale_ratio=10.0))
    telem = _telemetry()
    x, y, w, h = _box(CAMERA, (12.0, 0.0), telem)
    assert estimator.update(Result((x, y, w, h)), FRAME, telem, 0.0) is not None
    lower = (x, y - 60.0, w, h)  # feet 60 px higher in the image: much further away
    assert estimator.update(Result(lower), FRAME, telem, 0.05) is None
    assert "range jump" in (estimator.last_rejection or "")


def test_a_gap_restarts_the_filter() -> None:
    estimator = TargetEstimator(CAMERA, EstimatorConfig(stale_after_s=0.5))
    telem = _telemetry()
    assert estimator.update(Result(_box(CAMERA, (12.0, 0.0), telem)), FRAME, telem, 0.0)
    est = estimator.update(Result(_box(CAMERA, (25.0, 8.0), telem)), FRAME, telem, 2.0)
    assert est is not None and est.target_vel_north_m_s == 0.0


@pytest.mark.parametrize(
    "result",
    [
        None,
        Result((300.0, 200.0, 20.0, 50.0), lost=True),
        Result((300.0, 200.0, 20.0, 50.0), score=-0.05),  # below the default min_score 0
        Result((300.0, 200.0, 20.0, 50.0), score=math.nan),
        Result((math.nan, 200.0, 20.0, 50.0)),
        Result((300.0, math.inf, 20.0, 50.0)),
        Result((300.0, 200.0, 0.0, 50.0)),
        Result((300.0, 200.0, -5.0, 50.0)),
        Result((2000.0, 200.0, 20.0, 50.0)),
    ],
)
def test_unusable_results_give_none(result: Result | None) -> None:
    assert TargetEstimator(CAMERA).update(result, FRAME, _telemetry(), 0.0) is None


def test_a_result_below_min_score_gives_none() -> None:
    strict = TargetEstimator(CAMERA, EstimatorConfig(min_score=0.3))
    box = (300.0, 200.0, 20.0, 50.0)
    assert strict.update(Result(box, score=0.29), FRAME, _telemetry(), 0.0) is None
    assert strict.update(Result(box, score=0.31), FRAME, _telemetry(), 0.0) is not None


@pytest.mark.parametrize(
    "telem",
    [_telemetry(height=math.nan), _telemetry(yaw=math.inf), _telemetry(n=math.nan)],
)
def test_bad_telemetry_gives_none(telem: Telemetry) -> None:
    box = (300.0, 200.0, 20.0, 50.0)
    assert TargetEstimator(CAMERA).update(Result(box), FRAME, telem, 0.0) is None


def test_bad_frame_size_or_time_gives_none() -> None:
    box = Result((300.0, 200.0, 20.0, 50.0))
    assert TargetEstimator(CAMERA).update(box, (0, 480), _telemetry(), 0.0) is None
    assert TargetEstimator(CAMERA).update(box, FRAME, _telemetry(), math.nan) is None


def test_looking_at_the_sky_falls_back_to_box_size() -> None:
    box = (300.0, 10.0, 20.0, 50.0)  # above the horizon (pitch 30, vfov ~64): ray misses
    camera = CameraModel(CameraIntrinsics(640, 480, 80.0), CameraMount(pitch_down_deg=5.0))
    est = TargetEstimator(camera).update(Result(box), FRAME, _telemetry(), 0.0)
    assert est is not None and est.range_source == "box"
    assert math.isfinite(est.range_m)


def test_wrap_deg() -> None:
    assert wrap_deg(190.0) == pytest.approx(-170.0)
    assert wrap_deg(-190.0) == pytest.approx(170.0)
    assert wrap_deg(45.0) == 45.0


def test_the_pixel_of_a_position_is_where_its_box_centre_was() -> None:
    # A box at 20 m (on a frame twice the camera model's size) gives a position; that
    # position, projected back, lands on the box centre. Behind the camera: None.
    telem = _telemetry(yaw=10.0)
    box = _box(CAMERA, (20.0, 4.0), telem)
    big = tuple(2.0 * v for v in box)
    estimator = TargetEstimator(CAMERA)
    est = estimator.update(Result(big), (1280, 960), telem, 0.0)  # type: ignore[arg-type]
    assert est is not None
    pixel = estimator.pixel_of(est.target_north_m, est.target_east_m, telem, (1280, 960))
    assert pixel is not None
    assert pixel[0] == pytest.approx(big[0] + big[2] / 2.0, abs=1.0)
    assert pixel[1] == pytest.approx(big[1] + big[3] / 2.0, abs=1.0)
    assert estimator.pixel_of(-20.0, 0.0, telem, (1280, 960)) is None
    assert estimator.pixel_of(math.nan, 0.0, telem, (1280, 960)) is None
