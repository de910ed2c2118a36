"""The estimator on the sim's ground-truth boxes: one camera model for renderer and app.

The sim renders its targets as 3-D boxes through ``follow.core.geometry``; the estimator reads
their pixel boxes back through the same model. Range and velocity must agree with the
world's truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from follow.config import EstimatorConfig
from follow.core.geometry import Pose
from follow.core.types import Telemetry
from follow.estimation.estimator import TargetEstimator
from sim.camera import SimCamera
from sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "configs" / "scenarios"


@dataclass(frozen=True)
class Result:
    box_xywh: tuple[float, float, float, float]
    score: float = 0.9
    lost: bool = False


def _camera(name: str) -> SimCamera:
    """The scenario's camera with a coarse ground texture (truth does not need the ground)."""
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    data = scenario.model_dump()
    data["world"] = {**data["world"], "texel_m": 1.0, "photo_textures": False}
    return SimCamera(type(scenario).model_validate(data), effects=False)


def _behind(target_ne: np.ndarray, heading_rad: float, distance_m: float, height_m: float,
            offset_rad: float = 0.0) -> tuple[Pose, Telemetry]:  # fmt: skip
    """A pose ``distance_m`` behind the target, looking at it."""
    back = heading_rad + math.pi + offset_rad
    n = float(target_ne[0]) + distance_m * math.cos(back)
    e = float(target_ne[1]) + distance_m * math.sin(back)
    yaw = math.atan2(float(target_ne[1]) - e, float(target_ne[0]) - n)
    pose = Pose(n, e, -height_m, yaw_rad=yaw)
    telem = Telemetry(north_m=n, east_m=e, down_m=-height_m, yaw_deg=math.degrees(yaw))
    return pose, telem


@pytest.mark.parametrize("name", ["walking_person", "runner_occlusion", "crossing_lookalikes"])
def test_range_matches_the_world(name: str) -> None:
    camera = _camera(name)
    checked = 0
    for t in np.linspace(0.0, 40.0, 17):
        state = camera.world.target_state(float(t))
        heading = math.atan2(state.velocity_ned_m_s[1], state.velocity_ned_m_s[0])
        for distance, offset in ((10.0, 0.0), (14.0, 0.4), (18.0, -0.3)):
            pose, telem = _behind(state.position_ned_m, heading, distance, 9.5, offset)
            truth = camera.truth(pose, float(t))
            if truth.box_xywh_px is None or truth.visible_fraction < 0.95:
                continue
            estimator = TargetEstimator(camera.camera, EstimatorConfig())
            size = (camera.width_px, camera.height_px)
            est = estimator.update(Result(truth.box_xywh_px), size, telem, float(t))
            assert est is not None
            true_range = math.hypot(state.position_ned_m[0] - pose.north_m,
                                    state.position_ned_m[1] - pose.east_m)  # fmt: skip
            assert est.range_source == "centre"
            assert est.range_m == pytest.approx(true_range, rel=0.02), (t, distance)
            assert abs(est.bearing_body_deg) < 3.0
            checked += 1
    assert checked >= 20


@pytest.mark.parametrize("name", ["walking_person", "crossing_lookalikes"])
def test_a_centre_height_learned_at_one_range_holds_at_others(name: str) -> None:
    camera = _camera(name)
    size = (camera.width_px, camera.height_px)
    state = camera.world.target_state(2.0)
    heading = math.atan2(state.velocity_ned_m_s[1], state.velocity_ned_m_s[0])
    pose, telem = _behind(state.position_ned_m, heading, 15.0, 9.5)
    truth = camera.truth(pose, 2.0)
    assert truth.box_xywh_px is not None
    estimator = TargetEstimator(camera.camera, EstimatorConfig(stale_after_s=0.01))
    assert estimator.update(Result(truth.box_xywh_px), size, telem, 2.0) is not None
    assert estimator.centre_height_m is not None
    checked = 0
    for i, t in enumerate(np.linspace(4.0, 40.0, 13)):
        state = camera.world.target_state(float(t))
        heading = math.atan2(state.velocity_ned_m_s[1], state.velocity_ned_m_s[0])
        for distance, offset, height in ((9.0, 0.3, 8.0), (12.0, 0.0, 9.5), (18.0, -0.4, 11.0)):
            pose, telem = _behind(state.position_ned_m, heading, distance, height, offset)
            truth = camera.truth(pose, float(t))
            if truth.box_xywh_px is None or truth.visible_fraction < 0.95:
                continue
            t_s = float(t) + 0.1 * (i * 3 + distance)  # each a restart (stale), same target
            est = estimator.update(Result(truth.box_xywh_px), size, telem, t_s)
            assert est is not None and est.range_source == "centre"
            assert est.range_m == pytest.approx(distance, rel=0.03), (t, distance)
            checked += 1
    assert checked >= 20


def test_velocity_matches_the_world() -> None:
    camera = _camera("walking_person")
    estimator = TargetEstimator(camera.camera, EstimatorConfig())
    size = (camera.width_px, camera.height_px)
    state = camera.world.target_state(1.0)
    pose, telem = _behind(state.position_ned_m, 0.0, 12.0, 9.5)
    errors = []
    for i in range(150):  # 5 s at 30 fps from a hovering drone
        t = 1.0 + i / 30.0
        truth = camera.truth(pose, t)
        assert truth.box_xywh_px is not None
        est = estimator.update(Result(truth.box_xywh_px), size, telem, t)
        assert est is not None
        if i >= 90:
            v = camera.world.target_state(t).velocity_ned_m_s
            errors.append(math.hypot(est.target_vel_north_m_s - v[0],
                                     est.target_vel_east_m_s - v[1]))  # fmt: skip
    assert max(errors) < 0.35
